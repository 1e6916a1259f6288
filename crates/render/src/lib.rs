//! # wildhand-render
//!
//! A z-buffer triangle rasteriser for weak-perspective and pinhole cameras ([`raster`],
//! [`scene`]), overlays and views ([`overlay`]), and the synthetic pre-training data set
//! with its reader ([`synth`]).
#![deny(missing_docs)]

pub mod draw;
pub mod overlay;
pub mod photo;
pub mod raster;
pub mod scene;
pub mod synth;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written, or holds bad data.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Bad arguments.
    #[error("{0}")]
    Invalid(String),
    /// From the model crate.
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
}

impl Error {
    pub(crate) fn file(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Error::File { path: path.to_path_buf(), message: message.to_string() }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Encodes an RGB image as PNG (fast compression).
pub fn png_rgb(img: &image::RgbImage) -> Vec<u8> {
    encode(img.as_raw(), img.width(), img.height(), image::ExtendedColorType::Rgb8)
}

/// Encodes a greyscale image as PNG.
pub fn png_gray(img: &image::GrayImage) -> Vec<u8> {
    encode(img.as_raw(), img.width(), img.height(), image::ExtendedColorType::L8)
}

fn encode(raw: &[u8], w: u32, h: u32, t: image::ExtendedColorType) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::with_capacity(raw.len() / 2);
    let enc = image::codecs::png::PngEncoder::new_with_quality(&mut out, image::codecs::png::CompressionType::Fast, image::codecs::png::FilterType::Sub);
    // Encoding to memory with matching dimensions cannot fail.
    let _ = enc.write_image(raw, w, h, t);
    out
}

/// Writes an RGB image as PNG, atomically.
pub fn save_png(img: &image::RgbImage, path: &std::path::Path) -> Result<()> {
    Ok(wildhand_model::mesh_io::write_atomic(path, &png_rgb(img))?)
}

/// Reads an image file (PNG or JPEG) as RGB.
pub fn load_rgb(path: &std::path::Path) -> Result<image::RgbImage> {
    let r = image::ImageReader::open(path).map_err(|e| Error::file(path, e))?.with_guessed_format().map_err(|e| Error::file(path, e))?;
    Ok(r.decode().map_err(|e| Error::file(path, format!("cannot decode the image: {e}")))?.to_rgb8())
}

/// Reads an image file as greyscale.
pub fn load_gray(path: &std::path::Path) -> Result<image::GrayImage> {
    let r = image::ImageReader::open(path).map_err(|e| Error::file(path, e))?.with_guessed_format().map_err(|e| Error::file(path, e))?;
    Ok(r.decode().map_err(|e| Error::file(path, format!("cannot decode the image: {e}")))?.to_luma8())
}
