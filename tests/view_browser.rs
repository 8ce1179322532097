//! `mvlift view`'s pages in a real browser: headless Chromium (Debian's `chromium`, installed by
//! `.ci/run`) opens the viewers of a synthetic two-person project, of a prediction and of a run's
//! report, once for the page's DOM after its scripts ran (`--dump-dom`: the status, the errors the
//! page caught, its probe of the joints' screen pixels) and once for a screenshot of the same
//! size, and checks that nothing went wrong, that each person's skeleton is drawn in its colour
//! where its joints project, and that `#frame=N` shows frame N. With `CI=true` a missing Chromium
//! is a failure; otherwise the tests say why they did not run.

mod cli;
mod view_fixture;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cli::{ok, s};
use serde_json::Value;
use view_fixture::fixture;

/// The 3D view's size (`#size=`), inside a window wide enough for it and the panel.
const VIEW: (u32, u32) = (760, 540);
const WINDOW: &str = "--window-size=1100,760";
/// What headless Chromium needs on a machine without a display or a network (see the
/// `rust` machine notes): software WebGL, and no calls home.
const FLAGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
];
/// Virtual time the page gets to load, decode and draw (it advances at once when idle).
const BUDGET: &str = "--virtual-time-budget=15000";

fn ci() -> bool {
    std::env::var("CI").map(|v| v == "true" || v == "1").unwrap_or(false)
}

/// Chromium on PATH, or `None` with the reason printed (a failure with `CI=true`).
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let found = ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|n| std::env::split_paths(&path).map(move |d| d.join(n)))
        .find(|p| p.is_file());
    if found.is_none() {
        assert!(
            !ci(),
            "CI=true and no chromium on PATH: .ci/run installs it (apt-get install -y chromium)"
        );
        eprintln!("view_browser tests NOT RUN: no chromium on PATH (apt-get install chromium); set CI=true to make this a failure");
    }
    found
}

/// Runs `cmd` to its end, killing it after two minutes.
fn run(mut cmd: Command) -> Vec<u8> {
    let out = std::env::temp_dir().join(format!(
        "mvlift-chromium-{}-{:?}.out",
        std::process::id(),
        std::thread::current().id()
    ));
    let mut child = cmd
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromium starts");
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("chromium did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let bytes = std::fs::read(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    bytes
}

/// A page as the browser left it.
struct Opened {
    status: String,
    errors: String,
    empty: String,
    probe: Value,
    /// The screenshot, RGB rows.
    pixels: Vec<u8>,
    width: usize,
}

/// The text of the first element opening with `open` in `dom` (entities undone).
fn element(dom: &str, open: &str) -> String {
    let Some(at) = dom.find(open) else { return String::new() };
    let rest = &dom[at..];
    let start = rest.find('>').unwrap() + 1;
    let end = rest[start..].find("</").unwrap();
    rest[start..start + end]
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

/// [`open_as`] with a screenshot.
fn open(chromium: &Path, page: &Path, hash: &str) -> Opened {
    open_as(chromium, page, hash, true)
}

/// The page's DOM after its scripts ran, and with `shot` a screenshot of the same size (without
/// it `pixels` is empty: for checks of the DOM only, one browser start fewer).
fn open_as(chromium: &Path, page: &Path, hash: &str, shot: bool) -> Opened {
    let url = format!(
        "file://{}#{hash}&size={}x{}",
        page.canonicalize().unwrap().display(),
        VIEW.0,
        VIEW.1
    );
    let profile = |what: &str| {
        let d = page.with_extension(format!("{what}-profile-{:?}", std::thread::current().id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    };
    let browser = |what: &str| {
        let mut c = Command::new(chromium);
        c.args(FLAGS)
            .arg(format!("--user-data-dir={}", profile(what).display()))
            .args([WINDOW, BUDGET]);
        c
    };
    let mut c = browser("dom");
    c.args(["--dump-dom", &url]);
    let dom = String::from_utf8_lossy(&run(c)).into_owned();
    let _ = std::fs::remove_dir_all(profile("dom"));
    let body_tag = dom.split("<body").nth(1).and_then(|b| b.split('>').next()).unwrap_or("");
    let status = body_tag
        .split("data-status=\"")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .unwrap_or("")
        .to_string();
    let mut opened = Opened {
        status,
        errors: element(&dom, "<pre id=\"errors\""),
        empty: element(&dom, "<div id=\"empty\""),
        probe: serde_json::from_str(&element(&dom, "<pre id=\"probe\"")).unwrap_or(Value::Null),
        pixels: Vec::new(),
        width: 0,
    };
    if !shot {
        return opened;
    }
    let png_path = page.with_extension(format!("{:?}.png", std::thread::current().id()));
    let mut c = browser("shot");
    c.arg(format!("--screenshot={}", png_path.display())).arg(&url);
    run(c);
    let _ = std::fs::remove_dir_all(profile("shot"));
    let decoder = png::Decoder::new(
        std::fs::File::open(&png_path).unwrap_or_else(|e| panic!("no screenshot of {url}: {e}")),
    );
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    opened.pixels =
        buf[..info.buffer_size()].chunks(channels).flat_map(|p| [p[0], p[1], p[2]]).collect();
    opened.width = info.width as usize;
    let _ = std::fs::remove_file(&png_path);
    opened
}

impl Opened {
    /// The page loaded, drew, and caught no error (thrown, rejected or console.error).
    fn assert_fine(&self, what: &str) {
        assert_eq!(self.status, "ready", "{what}: errors {:?}", self.errors);
        assert!(self.errors.trim().is_empty(), "{what}: {}", self.errors);
    }

    fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// Of a person's projected joints, the fraction with a pixel of its colour at or next to it.
    fn drawn(&self, person: &Value) -> f64 {
        let hex = person["colour"].as_str().unwrap();
        let want: Vec<i32> =
            (0..3).map(|k| i32::from_str_radix(&hex[1 + 2 * k..3 + 2 * k], 16).unwrap()).collect();
        let joints = person["joints"].as_array().unwrap();
        let near = |x: usize, y: usize| {
            // sRGB rounding and the edge of the 8-pixel square: a few levels off
            (x.saturating_sub(1)..=x + 1)
                .flat_map(|x| (y.saturating_sub(1)..=y + 1).map(move |y| (x, y)))
                .any(|(x, y)| {
                    self.rgb(x, y).iter().zip(&want).all(|(&a, &b)| (a as i32 - b).abs() <= 12)
                })
        };
        let hits = joints
            .iter()
            .filter(|j| near(j[0].as_f64().unwrap() as usize, j[1].as_f64().unwrap() as usize))
            .count();
        hits as f64 / joints.len().max(1) as f64
    }

    /// Every person of the probe is drawn in its colour at most of its joints; returns them.
    fn people_drawn(&self, what: &str) -> Vec<Value> {
        let people =
            self.probe["people"].as_array().unwrap_or_else(|| panic!("{what}: no probe")).clone();
        for p in &people {
            assert!(
                p["joints"].as_array().unwrap().len() >= 10,
                "{what}: person {} has few joints on screen: {p}",
                p["id"]
            );
            let drawn = self.drawn(p);
            assert!(
                drawn >= 0.6,
                "{what}: person {} drawn in {} at {:.0} % of its joints",
                p["id"],
                p["colour"],
                100.0 * drawn
            );
        }
        people
    }
}

#[test]
fn a_synthetic_project_shows_two_people_in_their_colours_and_frame_n() {
    let Some(chromium) = chromium() else { return };
    let f = fixture("view-browser");
    let page = f.dir.join("project.html");
    ok(&["view", "--data", s(&f.project), "--out", s(&page), "--force"]);
    let at7 = open(&chromium, &page, "frame=7");
    at7.assert_fine("project, frame 7");
    assert_eq!(at7.probe["frame"], 7, "{}", at7.probe);
    let people = at7.people_drawn("project, frame 7");
    assert_eq!(people.len(), 2, "{}", at7.probe);
    assert_ne!(people[0]["colour"], people[1]["colour"], "two people, two colours");
    // frame 0 is another frame: its people stand elsewhere on the screen
    let at0 = open_as(&chromium, &page, "frame=0", false);
    at0.assert_fine("project, frame 0");
    assert_eq!(at0.probe["frame"], 0);
    let moved = |a: &Value, b: &Value| {
        a["joints"].as_array().unwrap().iter().zip(b["joints"].as_array().unwrap()).any(|(p, q)| {
            ((p[0].as_f64().unwrap() - q[0].as_f64().unwrap()).powi(2)
                + (p[1].as_f64().unwrap() - q[1].as_f64().unwrap()).powi(2))
            .sqrt()
                > 3.0
        })
    };
    assert!(
        moved(&at0.probe["people"][0], &at7.probe["people"][0]),
        "frames 0 and 7 drew the same skeleton"
    );
}

#[test]
fn a_prediction_is_drawn_and_a_camera_shows_its_detections() {
    let Some(chromium) = chromium() else { return };
    let f = fixture("view-browser");
    let page = f.dir.join("prediction.html");
    ok(&["view", s(&f.prediction), "--out", s(&page), "--force"]);
    let world = open(&chromium, &page, "frame=5");
    world.assert_fine("prediction");
    assert_eq!(
        (world.probe["frame"].as_u64(), world.probe["layer"].as_str()),
        (Some(5), Some("fused")),
        "{}",
        world.probe
    );
    assert!(!world.people_drawn("prediction").is_empty());
    let camera = mvlift::predict::Prediction::read(&f.prediction).unwrap().cameras[1].clone();
    let view = open(&chromium, &page, &format!("frame=5&camera={camera}"));
    view.assert_fine("prediction, a camera's view");
    assert_eq!(view.probe["camera"], camera.as_str(), "{}", view.probe);
    let detections = view.probe["detections"].as_array().unwrap();
    assert!(
        !detections.is_empty()
            && detections.iter().all(|d| d["points"].as_array().unwrap().len() >= 10),
        "{}",
        view.probe
    );
    view.people_drawn("prediction, a camera's view");
}

#[test]
fn a_run_report_viewer_opens_and_draws_the_test_split() {
    let Some(chromium) = chromium() else { return };
    let f = fixture("view-browser");
    let page = f.run.join("report/view.html");
    let opened = open(&chromium, &page, "frame=3");
    opened.assert_fine("report/view.html");
    assert_eq!(opened.probe["frame"], 3);
    assert!(!opened.people_drawn("report/view.html").is_empty());
}

#[test]
fn an_empty_prediction_says_so_and_a_broken_page_shows_its_error() {
    let Some(chromium) = chromium() else { return };
    let f = fixture("view-browser");
    let mut p = mvlift::predict::Prediction::read(&f.prediction).unwrap();
    p.frames.clear();
    let empty = f.dir.join("empty-prediction.json");
    p.write(&empty).unwrap();
    let page = f.dir.join("empty.html");
    ok(&["view", s(&empty), "--out", s(&page), "--force"]);
    let opened = open_as(&chromium, &page, "frame=0", false);
    assert_eq!(opened.status, "empty", "{}", opened.errors);
    assert!(opened.empty.contains("no person in any frame"), "{:?}", opened.empty);
    // the errors a page catches are seen: a scene of another format
    let good = f.dir.join("good.html");
    ok(&["view", s(&f.prediction), "--out", s(&good), "--force"]);
    let broken = f.dir.join("broken.html");
    std::fs::write(
        &broken,
        std::fs::read_to_string(&good).unwrap().replacen(
            "\"format\":\"mvlift-view/1\"",
            "\"format\":\"mvlift-view/0\"",
            1,
        ),
    )
    .unwrap();
    let opened = open_as(&chromium, &broken, "frame=0", false);
    assert_eq!(opened.status, "error");
    assert!(opened.errors.contains("mvlift-view/0"), "{:?}", opened.errors);
}
