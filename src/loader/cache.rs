//! Binary cache of a parsed (and triangulated) dataset, so a second run does not re-parse
//! thousands of JSON files.
//!
//! The cache file `<cache_dir>/dataset-<id>.mvds` is named by a hash of the dataset root's path
//! and of the load and triangulation options; inside, a **key** hashes the sorted list of every
//! file under the sequence folders with its size and modification time. A file added, removed,
//! or rewritten changes the key and the cache is rebuilt; so does a change of options, the cache
//! format, or the mvlift version.
//!
//! Format (little-endian): magic `MVLDSET1`, u32 format version, u64 key, the load report as a
//! length-prefixed JSON string, u8 skeleton, then sequences: name, cameras (name, K and R
//! row-major, t, dist, resolution, lens model), frames (number, person id, track id, truth body id, views
//! (camera, J x 2 joints, J vis), optional truth and triangulated poses (J x 3, J weights)), the
//! trailer `END!`, and the SHA-256 of every byte before it. A file that fails its checksum
//! (flipped bytes, truncation) or is otherwise unreadable is rebuilt, never trusted, and the
//! rebuild says so ([`CacheStatus::Rebuilt`]). Writes go to a temp file that is renamed into
//! place, so a crash never leaves a half-written cache; a process building a cache holds its lock
//! (`dataset-<id>.lock`), and another process that wants the same cache waits for it, then reads
//! what it wrote.

use glam::{Vec2, Vec3};
use std::path::{Path, PathBuf};

use crate::camera::{Camera, Lens};
use crate::data::batching::split::fnv1a;
use crate::data::formats::DataFormat;
use crate::data::frame::{Dataset, MultiViewFrame, Pose3d, Sequence, View};
use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::files::checksum::{sha256, DIGEST_BYTES};
use crate::files::lock::lock_waiting;
use crate::loader::{load_dataset, source_paths};
use crate::loader::{LoadOptions, LoadReport};
use crate::skeleton::SkeletonKind;
use crate::triangulate::{triangulate_dataset, TriangulateOptions};

const MAGIC: &[u8; 8] = b"MVLDSET1";
const TRAILER: &[u8; 4] = b"END!";
// 2: the load report counts dropped keypoints; triangulated weights are confidences
// 3: each camera's lens model (u8: 0 standard, 1 fisheye) after its resolution
// 4: the SHA-256 of the file after the trailer
// 5: each frame's person id (u32) after its number, and its truth body's id (u8 0, or 1 and i64)
// 6: the same bytes; `people = "one"` keeps every track of the subject (a cache of 5 holds one)
// 7: the same bytes; the report counts negative confidences, cameras seeing no one, image sizes
//    questioned (a cache of 6 never counted them)
// 8: each frame's track id (u32) after its person id (windows never read across two tracks)
const FORMAT_VERSION: u32 = 8;

/// Whether the dataset came from the cache.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheStatus {
    /// Read from this cache file.
    Hit(PathBuf),
    /// Parsed from the source and written to this cache file.
    Built(PathBuf),
    /// The cache file was damaged (`why`): parsed again from the source and rewritten.
    Rebuilt { path: PathBuf, why: String },
}

/// Loads `root` through the cache in `cache_dir` when one is given (the parsed dataset only, not
/// triangulated: the caller triangulates) and it can hold what `opts` asks for, else directly;
/// also returns the lines that tell the user what the cache did. The cache keeps the network's
/// joints only, so a load with the detector's extra markers (`opts.markers`) reads the
/// detections themselves.
pub fn load_maybe_cached(
    root: &Path,
    opts: &LoadOptions,
    cache_dir: Option<&Path>,
) -> Result<(Dataset, LoadReport, Vec<String>)> {
    match cache_dir {
        Some(_) if opts.markers => {
            let (data, report) = crate::loader::load_dataset(root, opts)?;
            let note = "read the detections themselves: the cache does not keep the detector's extra markers";
            Ok((data, report, vec![note.to_string()]))
        }
        Some(dir) => {
            let (data, report, status) = load_cached(root, opts, None, dir)?;
            let mut notes: Vec<String> = status.damage_note().into_iter().collect();
            if let CacheStatus::Hit(p) = status {
                notes.push(format!("read the parsed dataset from the cache {}", p.display()));
            }
            Ok((data, report, notes))
        }
        None => crate::loader::load_dataset(root, opts).map(|(d, r)| (d, r, Vec::new())),
    }
}

impl CacheStatus {
    /// The line that tells the user what happened to a damaged cache, if one was.
    pub fn damage_note(&self) -> Option<String> {
        match self {
            CacheStatus::Rebuilt { path, why } => Some(format!(
                "the dataset cache {} was damaged ({why}): rebuilt from the source files",
                path.display()
            )),
            _ => None,
        }
    }
}

/// What a cache file held.
enum Found {
    /// No file.
    Nothing,
    /// Of another key (the source or the options changed) or format version.
    Stale,
    /// Damaged: why.
    Damaged(String),
    Good(Box<(Dataset, LoadReport)>),
}

/// Loads the dataset under `root` (see [`load_dataset`]), triangulated with `tri` when given,
/// through the cache in `cache_dir`.
pub fn load_cached(
    root: &Path,
    opts: &LoadOptions,
    tri: Option<&TriangulateOptions>,
    cache_dir: &Path,
) -> Result<(Dataset, LoadReport, CacheStatus)> {
    let settings = format!(
        "{}|{}|{}",
        serde_json::to_string(opts).unwrap_or_default(),
        serde_json::to_string(&tri).unwrap_or_default(),
        env!("CARGO_PKG_VERSION")
    );
    crate::data::formats::frame_files::check_root(root, "--data")?;
    if cache_dir.exists() && !cache_dir.is_dir() {
        return Err(Error::refused(cache_dir, "--cache", "is a file, not a folder: give a folder for the parsed dataset's cache (made if missing), or leave --cache out"));
    }
    let canonical = root.canonicalize().map_err(|e| Error::io(root, e))?;
    let id = fnv1a(format!("{}|{settings}", canonical.display()).as_bytes());
    let path = cache_dir.join(format!("dataset-{id:016x}.mvds"));
    let key = source_key(root, opts.format)? ^ fnv1a(settings.as_bytes()).rotate_left(17);
    std::fs::create_dir_all(cache_dir).map_err(|e| Error::io(cache_dir, e))?;
    // held from the read to the write: a second process asking for this cache waits, then hits
    let _lock = lock_waiting(&path.with_extension("lock"), |who| {
        eprintln!("waiting for {who}, which is writing the dataset cache {}", path.display())
    })?;
    let damage = match read(&path, key) {
        Found::Good(found) => {
            let (data, report) = *found;
            return Ok((data, report, CacheStatus::Hit(path)));
        }
        Found::Damaged(why) => Some(why),
        Found::Nothing | Found::Stale => None,
    };
    let (mut data, mut report) = load_dataset(root, opts)?;
    if let Some(t) = tri {
        report.triangulation = Some(triangulate_dataset(&mut data, t));
    }
    write(&path, key, &data, &report)?;
    let status = match damage {
        Some(why) => CacheStatus::Rebuilt { path, why },
        None => CacheStatus::Built(path),
    };
    Ok((data, report, status))
}

/// Hash of every file of the dataset under `root` (Panoptic's sequence folders, pose2sim's
/// calibration and `pose/` folders): relative path, size, mtime.
pub fn source_key(root: &Path, format: DataFormat) -> Result<u64> {
    let mut entries = Vec::new();
    for path in source_paths(root, format)? {
        if path.is_file() {
            entries.push(stamp(&path, &std::fs::metadata(&path).map_err(|e| Error::io(&path, e))?));
        } else {
            walk(&path, &mut entries)?;
        }
    }
    entries.sort();
    let mut text = String::new();
    for (p, size, mtime) in entries {
        let rel = p.strip_prefix(root).unwrap_or(&p);
        text.push_str(&format!("{}\t{size}\t{mtime}\n", rel.display()));
    }
    Ok(fnv1a(text.as_bytes()))
}

fn walk(dir: &Path, out: &mut Vec<(PathBuf, u64, u128)>) -> Result<()> {
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let path = e.path();
        let meta = e.metadata().map_err(|err| Error::io(&path, err))?;
        if meta.is_dir() {
            walk(&path, out)?;
        } else {
            out.push(stamp(&path, &meta));
        }
    }
    Ok(())
}

/// A file's path, size and modification time (ns since the epoch; 0 where unknown).
fn stamp(path: &Path, meta: &std::fs::Metadata) -> (PathBuf, u64, u128) {
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    (path.to_path_buf(), meta.len(), mtime)
}

/// Writes the cache file (temp file, then rename).
pub fn write(path: &Path, key: u64, data: &Dataset, report: &LoadReport) -> Result<()> {
    let mut w = Writer(Vec::with_capacity(1 << 20));
    w.0.extend_from_slice(MAGIC);
    w.u32(FORMAT_VERSION);
    w.u64(key);
    w.str(&serde_json::to_string(report).unwrap_or_default());
    w.0.push(match data.skeleton {
        SkeletonKind::Body => 0,
        SkeletonKind::BodyHands => 1,
    });
    w.u32(data.sequences.len() as u32);
    for s in &data.sequences {
        w.str(&s.name);
        w.u32(s.cameras.len() as u32);
        for c in &s.cameras {
            w.str(&c.name);
            w.f32s(&c.k_rows());
            w.f32s(&c.r_rows());
            w.f32s(&c.t.to_array());
            w.f32s(&c.dist);
            w.u32(c.resolution[0]);
            w.u32(c.resolution[1]);
            w.0.push(match c.lens {
                Lens::Standard => 0,
                Lens::Fisheye => 1,
            });
        }
        w.u32(s.frames.len() as u32);
        for f in &s.frames {
            w.u32(f.frame);
            w.u32(f.person);
            w.u32(f.track);
            match f.truth_id {
                None => w.0.push(0),
                Some(id) => {
                    w.0.push(1);
                    w.u64(id as u64);
                }
            }
            w.u32(f.views.len() as u32);
            for v in &f.views {
                w.u32(v.camera as u32);
                for p in &v.joints {
                    w.f32s(&p.to_array());
                }
                w.f32s(&v.vis);
            }
            for pose in [&f.truth, &f.triangulated] {
                match pose {
                    None => w.0.push(0),
                    Some(p) => {
                        w.0.push(1);
                        for x in &p.joints {
                            w.f32s(&x.to_array());
                        }
                        w.f32s(&p.weight);
                    }
                }
            }
        }
    }
    w.0.extend_from_slice(TRAILER);
    let digest = sha256(&w.0);
    w.0.extend_from_slice(&digest);
    write_atomically(path, |out| out.write_all(&w.0).map_err(|e| Error::io(path, e)))
}

/// What the cache file at `path` holds for `key`.
fn read(path: &Path, key: u64) -> Found {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Found::Nothing,
        Err(e) => return Found::Damaged(format!("unreadable: {e}")),
    };
    let mut r = Reader { b: &bytes, at: 0 };
    match (r.take(8), r.u32(), r.u64()) {
        (Some(m), Some(v), Some(k)) if m == MAGIC => {
            if v != FORMAT_VERSION || k != key {
                return Found::Stale;
            }
        }
        (Some(m), ..) if m != MAGIC => {
            return Found::Damaged("not a dataset cache: wrong magic bytes".into())
        }
        _ => return Found::Damaged(format!("truncated to {} bytes", bytes.len())),
    }
    let Some(body_len) = bytes.len().checked_sub(DIGEST_BYTES) else {
        return Found::Damaged(format!("truncated to {} bytes", bytes.len()));
    };
    if sha256(&bytes[..body_len])[..] != bytes[body_len..] {
        return Found::Damaged(format!(
            "its SHA-256 does not match its content ({} bytes): flipped bytes or truncation",
            bytes.len()
        ));
    }
    match decode(&bytes[..body_len], r.at) {
        Some(found) => Found::Good(Box::new(found)),
        None => Found::Damaged("its content does not decode to a consistent dataset".into()),
    }
}

/// The dataset and load report of a checksummed cache body, from `at` (after the key).
fn decode(bytes: &[u8], at: usize) -> Option<(Dataset, LoadReport)> {
    let mut r = Reader { b: bytes, at };
    let report: LoadReport = serde_json::from_str(&r.str()?).ok()?;
    let skeleton = match r.take(1)?[0] {
        0 => SkeletonKind::Body,
        1 => SkeletonKind::BodyHands,
        _ => return None,
    };
    let j = skeleton.joints();
    let mut sequences = Vec::new();
    for _ in 0..r.u32()? {
        let name = r.str()?;
        let mut cameras = Vec::new();
        for _ in 0..r.u32()? {
            let cname = r.str()?;
            let k = r.f32s(9)?;
            let rr = r.f32s(9)?;
            let t = r.f32s(3)?;
            let d = r.f32s(5)?;
            let res = [r.u32()?, r.u32()?];
            let rows = |m: &[f32]| [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]];
            let cam = Camera::from_rows(
                cname,
                rows(&k),
                rows(&rr),
                [t[0], t[1], t[2]],
                [d[0], d[1], d[2], d[3], d[4]],
                res,
            );
            cameras.push(match r.take(1)?[0] {
                0 => cam,
                1 => cam.with_fisheye(),
                _ => return None,
            });
        }
        let n_frames = r.u32()? as usize;
        let mut frames = Vec::with_capacity(n_frames.min(1 << 24));
        for _ in 0..n_frames {
            let frame = r.u32()?;
            let person = r.u32()?;
            let track = r.u32()?;
            let truth_id = match r.take(1)?[0] {
                0 => None,
                1 => Some(r.u64()? as i64),
                _ => return None,
            };
            let n_views = r.u32()? as usize;
            let mut views = Vec::with_capacity(n_views.min(1024));
            for _ in 0..n_views {
                let camera = r.u32()? as usize;
                let joints =
                    r.f32s(2 * j)?.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect();
                let vis = r.f32s(j)?;
                views.push(View { camera, joints, vis });
            }
            let mut poses = [None, None];
            for p in &mut poses {
                if r.take(1)?[0] == 1 {
                    let joints = r
                        .f32s(3 * j)?
                        .chunks_exact(3)
                        .map(|c| Vec3::new(c[0], c[1], c[2]))
                        .collect();
                    *p = Some(Pose3d { joints, weight: r.f32s(j)? });
                }
            }
            let [truth, triangulated] = poses;
            frames.push(MultiViewFrame {
                frame,
                person,
                track,
                views,
                truth,
                truth_id,
                triangulated,
            });
        }
        sequences.push(Sequence { name, cameras, frames });
    }
    if r.take(4)? != TRAILER || r.at != bytes.len() {
        return None;
    }
    let data = Dataset { skeleton, markers: false, sequences };
    // a cache that decodes to an inconsistent dataset is not trusted
    data.check().ok()?;
    Some((data, report))
}

struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.b.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn f32s(&mut self, n: usize) -> Option<Vec<f32>> {
        let s = self.take(n.checked_mul(4)?)?;
        Some(s.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }
    fn str(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
}
