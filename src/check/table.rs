//! The check's report: one fixed-width line per compared tensor and a summary line.

use crate::check::compare::TensorCheck;
use crate::check::run::CheckReport;

/// The header line of [`line`]'s columns.
pub fn header() -> String {
    format!(
        "{:<44} {:<12} {:>10} {:>10} {:>22}  {}",
        "case/tensor", "shape", "max abs", "max rel", "tol (atol + rtol|b|)", "result"
    )
}

/// One tensor: name, shape, largest absolute and relative difference, tolerance, OK/FAIL.
pub fn line(c: &TensorCheck) -> String {
    let shape = c.shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("x");
    let mut verdict = if c.ok() { "OK".to_string() } else { format!("FAIL ({})", c.cmp) };
    if let Some(note) = &c.note {
        verdict.push_str(&format!(" [{note}]"));
    }
    format!(
        "{:<44} {:<12} {:>10.3e} {:>10.3e} {:>10.1e} + {:>7.1e}  {}",
        format!("{}/{}", c.case, c.tensor),
        shape,
        c.cmp.max_abs,
        c.cmp.max_rel,
        c.cmp.tol.atol,
        c.cmp.tol.rtol,
        verdict
    )
}

/// The summary: how many tensors were compared and how many failed, on which adapter.
pub fn summary(r: &CheckReport) -> String {
    let n = r.checks().count();
    let bad = r.failures();
    let verdict = if r.ok() { "PASS" } else { "FAIL" };
    format!(
        "{verdict}: {} of {n} tensors within tolerance, {bad} FAIL, {} cases, GPU {}",
        n - bad,
        r.cases.len(),
        r.adapter
    )
}

/// The whole report: header, one line per tensor, summary.
pub fn render(r: &CheckReport) -> String {
    let mut s = header();
    s.push('\n');
    for c in r.checks() {
        s.push_str(&line(c));
        s.push('\n');
    }
    s.push_str(&summary(r));
    s.push('\n');
    s
}
