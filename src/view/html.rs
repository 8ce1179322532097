//! The viewer page: one self-contained HTML file. The page's markup, style and script live in
//! `viewer/` (see `viewer/README.md`), three.js r185 (npm `three@0.185.1`, MIT) in
//! `viewer/vendor/`, all compiled in with `include_str!`; the scene goes in as JSON
//! ([`crate::view::encode`]). Nothing is fetched when the page opens: the script modules are
//! inlined as text and turned into `blob:` modules by `viewer/boot.js`.

use crate::view::encode::encode;
use crate::view::scene::Scene;

/// The npm version of three.js in `viewer/vendor/`.
pub const THREE_VERSION: &str = "0.185.1";

const PAGE: &str = include_str!("../../viewer/page.html");
const STYLE: &str = include_str!("../../viewer/viewer.css");
const BOOT: &str = include_str!("../../viewer/boot.js");
const LICENCE: &str = include_str!("../../viewer/vendor/LICENSE");

/// Every script module, by the name the page's import map gives it.
pub const MODULES: [(&str, &str); 12] = [
    ("three/core", include_str!("../../viewer/vendor/three.core.min.js")),
    ("three", include_str!("../../viewer/vendor/three.module.min.js")),
    (
        "three/addons/controls/OrbitControls.js",
        include_str!("../../viewer/vendor/OrbitControls.js"),
    ),
    ("mvlift/colours.js", include_str!("../../viewer/js/colours.js")),
    ("mvlift/cameras.js", include_str!("../../viewer/js/cameras.js")),
    ("mvlift/data.js", include_str!("../../viewer/js/data.js")),
    ("mvlift/skeleton.js", include_str!("../../viewer/js/skeleton.js")),
    ("mvlift/people.js", include_str!("../../viewer/js/people.js")),
    ("mvlift/overlay.js", include_str!("../../viewer/js/overlay.js")),
    ("mvlift/world.js", include_str!("../../viewer/js/world.js")),
    ("mvlift/panel.js", include_str!("../../viewer/js/panel.js")),
    ("mvlift/main.js", include_str!("../../viewer/js/main.js")),
];

/// Text that may sit inside `<script>`: no `</script` and no `<!--` (which would end or change
/// the element), written as JSON's `<\/` and `\u003c!--` (JSON text has `<` only inside strings).
fn json_in_script(json: &str) -> String {
    json.replace("</", "<\\/").replace("<!--", "\\u003c!--")
}

fn html_text(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Whether `text` can be inlined as a script element's content as it is.
pub fn script_safe(text: &str) -> bool {
    let lower = text.to_ascii_lowercase();
    !lower.contains("</script") && !lower.contains("<!--")
}

/// `template` with each `{{KEY}}` replaced by its value, in one pass (a value is never scanned
/// for keys, so a name holding `{{SCENE}}` stays text).
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some(at) = rest.find("{{") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 2..];
        match after
            .find("}}")
            .and_then(|end| values.iter().find(|(k, _)| *k == &after[..end]).map(|v| (end, v.1)))
        {
            Some((end, value)) => {
                out.push_str(value);
                rest = &after[end + 2..];
            }
            None => {
                out.push_str("{{");
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// The whole page of `scene`.
pub fn page(scene: &Scene) -> String {
    page_of(encode(scene), &scene.title)
}

/// The whole page of an encoded scene titled `title`. Each sequence's packed block (base64,
/// which holds no `<`) goes in a `<script id="scene-data-<i>">` of its own rather than in the
/// JSON: the page then never runs JSON.parse over tens of megabytes.
pub fn page_of(mut encoded: serde_json::Value, title: &str) -> String {
    let blocks: String = encoded["sequences"]
        .as_array_mut()
        .into_iter()
        .flatten()
        .enumerate()
        .filter_map(|(i, q)| {
            let data = q.as_object_mut()?.remove("data")?;
            Some(format!(
                "<script type=\"text/plain\" id=\"scene-data-{i}\">{}</script>\n",
                data.as_str()?
            ))
        })
        .collect();
    let json = serde_json::to_string(&encoded).expect("the scene serialises");
    let modules: String = MODULES
        .iter()
        .map(|(name, text)| {
            assert!(script_safe(text), "module {name} cannot be inlined in a <script> element");
            format!("<script type=\"text/plain\" data-module=\"{name}\">{text}</script>\n")
        })
        .collect();
    let title = html_text(title);
    let version = THREE_VERSION.trim_start_matches("0.");
    fill(
        PAGE,
        &[
            ("TITLE", &title),
            ("THREE_VERSION", version),
            ("STYLE", STYLE),
            ("LICENCE", &html_text(LICENCE)),
            ("SCENE", &json_in_script(&json)),
            ("SCENE_DATA", &blocks),
            ("MODULES", &modules),
            ("BOOT", BOOT),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_inlined_script_is_safe_inside_a_script_element() {
        for (name, text) in MODULES.iter().chain(&[("boot", BOOT)]) {
            assert!(script_safe(text), "{name}");
        }
        let j = json_in_script(r#"{"title":"</script><!-- x"}"#);
        assert!(script_safe(&j), "{j}");
        let back: serde_json::Value = serde_json::from_str(&j).unwrap();
        assert_eq!(back["title"], "</script><!-- x");
    }

    #[test]
    fn filling_the_template_does_not_rescan_values() {
        let out = fill("a {{X}} b {{Y}} {{unknown}}", &[("X", "{{Y}}"), ("Y", "y")]);
        assert_eq!(out, "a {{Y}} b y {{unknown}}");
    }
}
