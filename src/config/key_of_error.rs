//! Which key of a config file a TOML or serde error is about.

/// The dotted key a toml/serde error is about (`model.hiden`), found from the error's position:
/// the key on that line, prefixed by the `[table]` header above it. Falls back to the name in the
/// message (`unknown field `x``), so the key is never blank.
pub(super) fn parse_error_key(e: &toml::de::Error, text: &str) -> String {
    if let Some(span) = e.span() {
        let start = span.start.min(text.len());
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
        let line = text[line_start..].lines().next().unwrap_or("").trim();
        let header = |l: &str| {
            l.trim()
                .strip_prefix('[')
                .and_then(|l| l.split(']').next())
                .map(|h| h.trim().trim_matches('[').trim().to_string())
        };
        if let Some((key, _)) = line.split_once('=') {
            let key = key.trim().trim_matches('"');
            let table = text[..line_start].lines().rev().find_map(header);
            return match table {
                Some(t) if !t.is_empty() => format!("{t}.{key}"),
                _ => key.to_string(),
            };
        }
        if let Some(h) = header(line) {
            return h;
        }
    }
    let msg = e.message();
    for marker in ["unknown field `", "unknown variant `", "missing field `"] {
        if let Some(start) = msg.find(marker) {
            let rest = &msg[start + marker.len()..];
            if let Some(end) = rest.find('`') {
                return rest[..end].to_string();
            }
        }
    }
    "toml".to_string()
}
