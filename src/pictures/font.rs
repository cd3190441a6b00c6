//! The one font every picture is measured with: DejaVu Sans, embedded in the binary.
//!
//! plotters lays text out (label areas, legends, centred notes) by measuring it with a
//! registered font, even when the SVG it writes only names a family; embedding the font
//! means no system font lookup and no download, on any machine.

use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

/// The family name the pictures and figures ask for.
pub const FAMILY: &str = "sans-serif";

static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as [`FAMILY`] once per process; later calls return the
/// first outcome.
pub fn font_ready() -> Result<(), String> {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    READY
        .get_or_init(|| {
            register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the embedded DejaVu Sans is not a valid font".to_string())
        })
        .clone()
}
