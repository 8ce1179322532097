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
    fn json_error_survives_multibyte_text() {
        let text = "{\"name\": \"caméra\", \"K\": [1, é]}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        let err = json_error(Path::new("c.json"), text, &e, "cameras").to_string();
        assert!(err.contains("`K`"), "{err}");
    }
}
