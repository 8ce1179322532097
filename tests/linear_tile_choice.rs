//! Choosing the linear tiles (`gpu::tiles`): timed once and cached per adapter and shape, a
//! damaged cache timed again with a line saying so, a named tile used everywhere, and bad names
//! refused with the candidates listed.

mod common;

use common::gpu;
use mvlift::config::Config;
use mvlift::gpu::kernels::linear_tile::LinearTile;
use mvlift::gpu::kernels::Kernels;
use mvlift::gpu::tiles::{choose_with_cache, Source, TileSetting};
use mvlift::model::MlpSpec;

/// Width 64 at 16 rows: only the hidden layer's three products reach `MIN_FLOPS`, so the test
/// times three shapes, not nine.
const MIN_FLOPS: f64 = 120e3;

fn spec() -> MlpSpec {
    MlpSpec { joints: 18, visibility_input: false, hidden: 64, blocks: 1, dropout: 0.5, window: 1 }
}

#[test]
fn tiles_are_timed_once_then_read_from_the_cache_and_a_damaged_cache_is_rebuilt() {
    let Some(ctx) = gpu() else { return };
    let kernels = Kernels::build(&ctx).unwrap();
    let path = common::scratch("tile-cache").join("tiles").join("linear-tiles.json");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, "{ not a tile cache").unwrap();
    let choose = |setting| {
        choose_with_cache(&ctx, &kernels, &spec(), 16, setting, Some(path.clone()), MIN_FLOPS)
            .unwrap()
    };
    let first = choose(TileSetting::Auto);
    let note = first.note.clone().expect("the damaged cache is named");
    assert!(note.contains("damaged") && note.contains("linear-tiles.json"), "{note}");
    let sources = |c: &mvlift::gpu::tiles::TileChoice, s: Source| {
        c.distinct().iter().filter(|p| p.source == s).count()
    };
    assert_eq!(sources(&first, Source::Tuned), 3, "{:?}", first.lines());
    assert!(sources(&first, Source::Small) > 0, "the first and last layers are too small");

    let second = choose(TileSetting::Auto);
    assert!(second.note.is_none(), "{:?}", second.note);
    assert_eq!(sources(&second, Source::Cached), 3, "{:?}", second.lines());
    assert_eq!(second.tiles(), first.tiles(), "the cache gives back what was timed");

    // Flip a byte of the file: the checksum catches it.
    let mut text = std::fs::read_to_string(&path).unwrap();
    let at = text.find("\"tile\": \"").unwrap() + 9;
    text.replace_range(at..at + 1, if &text[at..at + 1] == "3" { "6" } else { "3" });
    std::fs::write(&path, text).unwrap();
    let third = choose(TileSetting::Auto);
    assert!(third.note.as_deref().is_some_and(|n| n.contains("checksum")), "{:?}", third.note);

    let forced = LinearTile::CANDIDATES[1];
    let named = choose(TileSetting::Fixed(forced));
    assert!(named.layers.iter().flatten().all(|c| c.tile == forced && c.source == Source::Forced));
}

#[test]
fn a_tile_that_does_not_exist_is_refused_naming_it_and_the_candidates() {
    let cfg = "[train]\nlinear_tile = \"16x16x16/2x2\"\n";
    let e = Config::from_toml_str(cfg).unwrap_err().to_string();
    assert!(e.contains("train.linear_tile") && e.contains("16x16x16/2x2"), "{e}");
    assert!(e.contains(&LinearTile::SMALL.to_string()), "{e}");
    for t in LinearTile::CANDIDATES {
        let ok = format!("[train]\nlinear_tile = \"{t}\"\n");
        Config::from_toml_str(&ok).unwrap_or_else(|e| panic!("{t}: {e}"));
    }
}
