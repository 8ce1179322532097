//! Rendering plots to PNG files: a font for the text, an in-memory RGB canvas, an atomic write.
//!
//! plotters draws text through ab_glyph with a font registered at run time: [`Plotter::new`] looks
//! for a common sans-serif TrueType file on the system (DejaVu, Liberation, Noto, Free, Arial). If
//! none is found it warns once and the plots are drawn without any text (axes, bars and lines
//! only), rather than failing a training run at its very end.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;

/// Where sans-serif TTFs usually live (Debian/Ubuntu, Arch, Fedora, macOS, Windows).
const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Registers the first usable font as plotters' "sans-serif"; returns where it came from. Done
/// once per process.
fn register_system_font() -> Option<PathBuf> {
    static FONT: OnceLock<Option<PathBuf>> = OnceLock::new();
    FONT.get_or_init(|| {
        for candidate in FONT_CANDIDATES {
            let path = Path::new(candidate);
            let Ok(bytes) = std::fs::read(path) else { continue };
            // plotters keeps fonts for the life of the process: leak the bytes once.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Some(path.to_path_buf());
            }
        }
        eprintln!(
            "warning: mvlift report: no TrueType font found (looked for DejaVuSans.ttf and others under \
             /usr/share/fonts); plots are drawn without text. Install fonts-dejavu-core for labelled plots."
        );
        None
    })
    .clone()
}

/// Draws the report's plots. Text (titles, labels, legends) is drawn only when a font is available.
#[derive(Debug, Clone, Copy)]
pub struct Plotter {
    pub(crate) text: bool,
}

impl Plotter {
    /// Finds a system font (once per process); without one, plots have no text.
    pub fn new() -> Self {
        Plotter { text: register_system_font().is_some() }
    }

    /// Plots without any text, never touching fonts.
    pub fn without_text() -> Self {
        Plotter { text: false }
    }

    /// Whether titles, labels and legends are drawn.
    pub fn has_text(&self) -> bool {
        self.text
    }
}

impl Default for Plotter {
    fn default() -> Self {
        Plotter::new()
    }
}

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A plotters error as ours, naming the file being drawn.
pub(crate) fn plot_err<E: std::error::Error + Send + Sync>(
    path: &Path,
    e: DrawingAreaErrorKind<E>,
) -> Error {
    Error::io(path, std::io::Error::other(format!("drawing the plot failed: {e}")))
}

/// Renders `draw` on a white `size` canvas and writes it to `path` as an 8-bit RGB PNG, atomically.
pub(crate) fn render_png<F>(path: &Path, size: (u32, u32), draw: F) -> Result<()>
where
    F: FnOnce(&Area) -> Result<()>,
{
    let (w, h) = size;
    let mut rgb = vec![255u8; w as usize * h as usize * 3]; // (h, w, 3)
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        draw(&root)?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    write_atomically(path, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let to_io = |e: png::EncodingError| Error::io(path, std::io::Error::other(e.to_string()));
        let mut writer = enc.write_header().map_err(to_io)?;
        writer.write_image_data(&rgb).map_err(to_io)?;
        writer.finish().map_err(to_io)
    })
}

/// Distinct colours for series (the matplotlib "tab10" set).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}
