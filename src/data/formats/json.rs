//! Errors of JSON files that say where: the file, the nearest field name before the parse
//! error (so a `NaN` written by Python names its field), and the line and column. Shared by the
//! readers of OpenPose, Panoptic calibration and Panoptic 3D files.

use std::path::Path;

use crate::error::Error;

/// A JSON parse error with the file, the nearest field name before the error position (so a
/// `NaN` written by Python names its field), and the line and column.
pub fn json_error(path: &Path, text: &str, e: &serde_json::Error, default_field: &str) -> Error {
    let offset =
        text.split_inclusive('\n').take(e.line().saturating_sub(1)).map(str::len).sum::<usize>()
            + e.column().saturating_sub(1);
    // serde_json counts columns in bytes: step back to a character boundary before slicing
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let field = nearest_key(&text[..end]).unwrap_or_else(|| default_field.to_string());
    let hint = if text.contains("NaN") || text.contains("Infinity") {
        " (NaN and Infinity are not valid JSON numbers)"
    } else {
        ""
    };
    Error::data(path, field, format!("malformed JSON: {e}{hint}"))
}

/// `v` rounded to `decimals` decimals as `format!("{v:.decimals$}")` rounds it (the exact value,
/// ties to even), -0 made 0: what a writer that keeps its files short stores, and what reading
/// the old hand-written numbers (`{v:.4}` with its zeros trimmed) gave back.
pub fn rounded(v: f64, decimals: usize) -> f64 {
    let text = format!("{v:.decimals$}");
    text.parse::<f64>().expect("a formatted float parses") + 0.0
}

/// The last `"key":` in `before`.
fn nearest_key(before: &str) -> Option<String> {
    let bytes = before.as_bytes();
    let mut i = bytes.len();
    while i > 0 {
        i -= 1;
        if bytes[i] != b':' {
            continue;
        }
        let head = before[..i].trim_end();
        if let Some(stripped) = head.strip_suffix('"') {
            if let Some(start) = stripped.rfind('"') {
                return Some(stripped[start + 1..].to_string());
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_error_names_the_nearest_field() {
        let text = "{\"bodies\": [{\"id\": 0, \"joints19\": [1.0, NaN, 2.0]}]}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        let err = json_error(Path::new("b.json"), text, &e, "bodies").to_string();
        assert!(
            err.contains("b.json") && err.contains("`joints19`") && err.contains("NaN"),
            "{err}"
        );
    }

    #[test]
    fn rounded_numbers_are_short_and_read_back_as_written() {
        let v = [1.5, 0.0, -0.00001, 12.25, -3.0, 1e-4, 100.0625, 2.0 / 3.0];
        let r: Vec<f64> = v.iter().map(|&x| rounded(x, 4)).collect();
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(text, "[1.5,0.0,0.0,12.25,-3.0,0.0001,100.0625,0.6667]");
        assert_eq!(rounded(100.0625, 3), 100.062, "ties to even, as format! rounds");
        assert!(rounded(-0.00001, 4).is_sign_positive());
        let back: Vec<f64> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn json_error_survives_multibyte_text() {
        let text = "{\"name\": \"caméra\", \"K\": [1, é]}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        let err = json_error(Path::new("c.json"), text, &e, "cameras").to_string();
        assert!(err.contains("`K`"), "{err}");
    }
}
