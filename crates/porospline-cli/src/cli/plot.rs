//! SVG plots: one drawing area, written atomically.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Draws into a white SVG of `size` pixels with `draw`, then writes it to `path` atomically
/// (complete or not at all).
pub fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    porospline::io::write_atomic(path, |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}
