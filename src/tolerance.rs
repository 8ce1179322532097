//! Comparing two tensors: `|a - b| <= atol + rtol |b|` element-wise, with a report that names the
//! tensor, the worst element, both values, and the first few mismatches. Each use sets its own
//! tolerance with a comment saying why.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub atol: f64,
    pub rtol: f64,
}

impl Tolerance {
    pub const fn new(atol: f64, rtol: f64) -> Self {
        Tolerance { atol, rtol }
    }
}

/// The outcome of comparing `got` with the reference `want`.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub name: String,
    pub len: usize,
    pub tol: Tolerance,
    pub max_abs: f64,
    /// Largest `|a - b| / max(|b|, tiny)` over elements.
    pub max_rel: f64,
    /// Element with the largest excess over its tolerance (or the largest error when all pass).
    pub worst: Option<(usize, f64, f64)>,
    pub mismatches: usize,
    /// The first few failing elements: (index, got, want).
    pub first: Vec<(usize, f64, f64)>,
    /// Set when the lengths differ.
    pub len_mismatch: Option<(usize, usize)>,
}

impl Comparison {
    pub fn ok(&self) -> bool {
        self.len_mismatch.is_none() && self.mismatches == 0
    }
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some((g, w)) = self.len_mismatch {
            return write!(f, "{}: length {g}, expected {w}", self.name);
        }
        write!(
            f,
            "{}: {} of {} elements outside |a-b| <= {:e} + {:e}|b|; max abs {:.3e}, max rel {:.3e}",
            self.name,
            self.mismatches,
            self.len,
            self.tol.atol,
            self.tol.rtol,
            self.max_abs,
            self.max_rel
        )?;
        if let Some((i, g, w)) = self.worst {
            write!(f, "; worst [{i}] got {g:.7e} want {w:.7e}")?;
        }
        if !self.first.is_empty() {
            let s: Vec<String> =
                self.first.iter().map(|(i, g, w)| format!("[{i}] {g:.6e} vs {w:.6e}")).collect();
            write!(f, "; first: {}", s.join(", "))?;
        }
        Ok(())
    }
}

/// Compares element-wise; NaN anywhere is a mismatch.
pub fn compare<A: Into<f64> + Copy, B: Into<f64> + Copy>(
    name: &str,
    got: &[A],
    want: &[B],
    tol: Tolerance,
) -> Comparison {
    let mut c = Comparison {
        name: name.into(),
        len: want.len(),
        tol,
        max_abs: 0.0,
        max_rel: 0.0,
        worst: None,
        mismatches: 0,
        first: Vec::new(),
        len_mismatch: None,
    };
    if got.len() != want.len() {
        c.len_mismatch = Some((got.len(), want.len()));
        return c;
    }
    let mut worst_excess = f64::NEG_INFINITY;
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let (g, w): (f64, f64) = (g.into(), w.into());
        let d = (g - w).abs();
        let bound = tol.atol + tol.rtol * w.abs();
        // `!(d <= bound)` and not `d > bound`: a NaN difference must count as bad
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let bad = !(d <= bound) || g.is_nan() != w.is_nan();
        let d_or_inf = if d.is_nan() { f64::INFINITY } else { d };
        c.max_abs = c.max_abs.max(d_or_inf);
        c.max_rel = c.max_rel.max(d_or_inf / w.abs().max(1e-30));
        let excess = d_or_inf - bound;
        if excess > worst_excess {
            worst_excess = excess;
            c.worst = Some((i, g, w));
        }
        if bad {
            c.mismatches += 1;
            if c.first.len() < 5 {
                c.first.push((i, g, w));
            }
        }
    }
    c
}

/// Panics with the comparison's report unless every element is within tolerance (for tests).
pub fn assert_close<A: Into<f64> + Copy, B: Into<f64> + Copy>(
    name: &str,
    got: &[A],
    want: &[B],
    tol: Tolerance,
) {
    let c = compare(name, got, want, tol);
    assert!(c.ok(), "{c}");
}
