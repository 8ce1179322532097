//! Statistics of the detector's output against where it should have put each keypoint, kept as
//! histograms so that a paper-scale dataset needs no list of every keypoint.

use crate::data::synth::detector::family::{Family, FAMILIES};

/// Error histogram per family: 0.25 px bins up to 500 px, plus confidence bins, so statistics of
/// a paper-scale dataset need no list of every keypoint.
#[derive(Debug, Clone)]
pub struct DetectorStats {
    /// (12, 2000) counts of |error| in 0.25 px bins (the last bin holds everything beyond)
    pub err_hist: Vec<Vec<u64>>,
    /// (12, 50) counts of confidence in 0.02 bins
    pub conf_hist: Vec<Vec<u64>>,
    /// (12, 10) sum of |error| and count per confidence decile: how error falls with confidence
    pub err_by_conf: Vec<[(f64, u64); 10]>,
    /// keypoints the subject had inside the image and those reported, per family
    pub in_image: Vec<u64>,
    pub reported: Vec<u64>,
    pub gross: u64,
    /// keypoints with one coordinate clamped to 0 (the OpenPose edge artefact)
    pub edge_clamped: u64,
    pub swaps: u64,
    pub splits: u64,
    pub bystander_views: u64,
    pub views: u64,
}

const ERR_BINS: usize = 2000;
const ERR_BIN_PX: f64 = 0.25;

impl Default for DetectorStats {
    fn default() -> Self {
        DetectorStats {
            err_hist: vec![vec![0; ERR_BINS]; FAMILIES.len()],
            conf_hist: vec![vec![0; 50]; FAMILIES.len()],
            err_by_conf: vec![[(0.0, 0); 10]; FAMILIES.len()],
            in_image: vec![0; FAMILIES.len()],
            reported: vec![0; FAMILIES.len()],
            gross: 0,
            edge_clamped: 0,
            swaps: 0,
            splits: 0,
            bystander_views: 0,
            views: 0,
        }
    }
}

impl DetectorStats {
    /// Records one reported keypoint: its error (px) and confidence.
    pub fn add(&mut self, fam: Family, err: f64, conf: f32) {
        let f = fam.index();
        self.err_hist[f][((err / ERR_BIN_PX) as usize).min(ERR_BINS - 1)] += 1;
        self.conf_hist[f][((conf * 50.0) as usize).min(49)] += 1;
        let d = ((conf * 10.0) as usize).min(9);
        self.err_by_conf[f][d].0 += err;
        self.err_by_conf[f][d].1 += 1;
        self.reported[f] += 1;
    }

    pub fn merge(&mut self, o: &DetectorStats) {
        for f in 0..FAMILIES.len() {
            for (a, b) in self.err_hist[f].iter_mut().zip(&o.err_hist[f]) {
                *a += b;
            }
            for (a, b) in self.conf_hist[f].iter_mut().zip(&o.conf_hist[f]) {
                *a += b;
            }
            for (a, b) in self.err_by_conf[f].iter_mut().zip(&o.err_by_conf[f]) {
                a.0 += b.0;
                a.1 += b.1;
            }
            self.in_image[f] += o.in_image[f];
            self.reported[f] += o.reported[f];
        }
        self.gross += o.gross;
        self.edge_clamped += o.edge_clamped;
        self.swaps += o.swaps;
        self.splits += o.splits;
        self.bystander_views += o.bystander_views;
        self.views += o.views;
    }

    /// Quantile `q` of the error of family `fam`, px (bin centre), or `None` with no data.
    pub fn error_quantile(&self, fam: Family, q: f64) -> Option<f64> {
        quantile(&self.err_hist[fam.index()], q).map(|b| (b as f64 + 0.5) * ERR_BIN_PX)
    }

    /// Median confidence of family `fam`.
    pub fn confidence_median(&self, fam: Family) -> Option<f64> {
        quantile(&self.conf_hist[fam.index()], 0.5).map(|b| (b as f64 + 0.5) / 50.0)
    }

    /// Fraction of keypoints inside the image that were reported.
    pub fn reported_fraction(&self, fam: Family) -> f64 {
        let f = fam.index();
        self.reported[f] as f64 / self.in_image[f].max(1) as f64
    }

    /// Mean error per confidence decile (None where empty).
    pub fn error_by_confidence(&self, fam: Family) -> [Option<f64>; 10] {
        let mut out = [None; 10];
        for (d, &(s, n)) in self.err_by_conf[fam.index()].iter().enumerate() {
            if n > 0 {
                out[d] = Some(s / n as f64);
            }
        }
        out
    }
}

fn quantile(hist: &[u64], q: f64) -> Option<usize> {
    let total: u64 = hist.iter().sum();
    if total == 0 {
        return None;
    }
    let want = (q * total as f64).ceil().max(1.0) as u64;
    let mut acc = 0;
    for (b, &n) in hist.iter().enumerate() {
        acc += n;
        if acc >= want {
            return Some(b);
        }
    }
    Some(hist.len() - 1)
}
