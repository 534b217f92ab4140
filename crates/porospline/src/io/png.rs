//! PNG files of rendered previews.

use std::path::Path;

use super::{write_atomic, IoError, Result};
use crate::mesh::render::Image;

/// Writes a rendered preview as PNG, atomically; returns the bytes written.
pub fn write_png(image: &Image, path: &Path) -> Result<u64> {
    let buf = encode_png(image, path)?;
    write_atomic(path, |w| w.write_all(&buf))
}

/// The PNG bytes of a rendered preview (`path` names the file in errors).
pub fn encode_png(image: &Image, path: &Path) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new(&mut buf);
    image::ImageEncoder::write_image(
        encoder,
        &image.rgb,
        image.width as u32,
        image.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| IoError::io(path, std::io::Error::other(e)))?;
    Ok(buf)
}
