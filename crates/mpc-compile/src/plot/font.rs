//! The one font of all plots, compiled into the binary so that drawing text needs no system
//! font lookup (no fontconfig, no -dev packages). File and licence: `assets/fonts/` at the
//! workspace root (DejaVu Sans, Bitstream Vera licence; it has the glyphs ẑ and θ).

use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

/// Family name the renderer asks plotters for.
pub(crate) const FAMILY: &str = "sans-serif";

static DEJAVU_SANS: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/fonts/DejaVuSans.ttf"
));

/// Registers the font with plotters once per process; `false` if the bytes were rejected.
pub(crate) fn ensure_registered() -> bool {
    static DONE: OnceLock<bool> = OnceLock::new();
    *DONE.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold]
            .into_iter()
            .all(|style| register_font(FAMILY, style, DEJAVU_SANS).is_ok())
    })
}
