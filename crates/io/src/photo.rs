//! Photos in and pictures out: decoding a JPEG or PNG as a viewer shows it (EXIF
//! orientation applied, the 35 mm focal length read), and PNG / JPEG encoding and writing.

use crate::{Error, Result, write_atomic};
use std::path::Path;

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
pub fn save_png(img: &image::RgbImage, path: &Path) -> Result<()> {
    write_atomic(path, &png_rgb(img))
}

/// Writes a greyscale image as PNG, atomically.
pub fn save_png_gray(img: &image::GrayImage, path: &Path) -> Result<()> {
    write_atomic(path, &png_gray(img))
}

/// Encodes an RGB image as JPEG at `quality` (1 to 100).
pub fn jpeg(img: &image::RgbImage, quality: u8) -> Vec<u8> {
    let mut out = vec![];
    // Encoding an RGB image to memory cannot fail.
    let _ = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100)).encode_image(img);
    out
}

/// Reads an image file (PNG or JPEG) as RGB, turned upright by its EXIF orientation.
pub fn load_rgb(path: &Path) -> Result<image::RgbImage> {
    Ok(load_photo(path)?.image)
}

/// A photo as read: upright, and what its EXIF says of the lens.
pub struct LoadedPhoto {
    /// The pixels, turned by the EXIF orientation (as a viewer shows the photo).
    pub image: image::RgbImage,
    /// EXIF FocalLengthIn35mmFilm (millimetres), when present and positive.
    pub focal_35mm: Option<f64>,
}

/// Reads a photo (PNG or JPEG): the pixels turned upright by the EXIF orientation, and the
/// 35 mm equivalent focal length when the EXIF gives one.
pub fn load_photo(path: &Path) -> Result<LoadedPhoto> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_photo(&bytes, path)
}

/// Decodes a photo's bytes (JPEG or PNG, told by their content, never by a name) as
/// [`load_photo`] does; `name` is what errors call it (a path, or a request's field).
pub fn decode_photo(bytes: &[u8], name: &Path) -> Result<LoadedPhoto> {
    use image::ImageDecoder;
    // The content decides, never the name: a file of other bytes (a text file named x.jpg)
    // is said to be no image, not read as a broken JPEG.
    let format = photo_format(bytes).ok_or_else(|| Error::content(name, not_a_photo(bytes)))?;
    let mut r = image::ImageReader::new(std::io::Cursor::new(bytes));
    r.set_format(format);
    // The JPEG decoder fills a cut-off file with grey rather than failing: a JPEG must end
    // with its end-of-image marker (a little trailing padding allowed).
    if r.format() == Some(image::ImageFormat::Jpeg) {
        let tail = &bytes[bytes.len().saturating_sub(4096)..];
        if !tail.windows(2).any(|w| w == [0xFF, 0xD9]) {
            return Err(Error::content(name, "the JPEG is truncated (no end-of-image marker)"));
        }
    }
    let mut dec = r.into_decoder().map_err(|e| Error::content(name, format!("cannot decode the image: {e}")))?;
    let exif = dec.exif_metadata().ok().flatten();
    let orientation = exif.as_deref().and_then(image::metadata::Orientation::from_exif_chunk).unwrap_or(image::metadata::Orientation::NoTransforms);
    let mut img = image::DynamicImage::from_decoder(dec).map_err(|e| Error::content(name, format!("cannot decode the image: {e}")))?;
    img.apply_orientation(orientation);
    Ok(LoadedPhoto { image: img.into_rgb8(), focal_35mm: exif.as_deref().and_then(exif_focal_35mm) })
}

/// The photo format `bytes` start as: JPEG (`FF D8 FF`) or PNG (its 8-byte signature).
pub fn photo_format(bytes: &[u8]) -> Option<image::ImageFormat> {
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some(image::ImageFormat::Jpeg)
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(image::ImageFormat::Png)
    } else {
        None
    }
}

/// Why bytes that are neither JPEG nor PNG are no photo, in words: what they look like.
fn not_a_photo(bytes: &[u8]) -> String {
    let head = &bytes[..bytes.len().min(512)];
    let what = if bytes.is_empty() {
        "it is empty".to_string()
    } else if let Ok(f) = image::guess_format(head) {
        format!("it looks like {f:?}, which is not read")
    } else if head.iter().all(|&b| matches!(b, b'\t' | b'\n' | b'\r') || b >= 0x20 && b != 0x7f) && std::str::from_utf8(head).map_or_else(|e| e.error_len().is_none(), |_| true) {
        "it looks like text".to_string()
    } else {
        format!("it starts with bytes {}", head.iter().take(4).map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" "))
    };
    format!("not a JPEG or PNG image ({what}; only JPEG and PNG photos are read)")
}

/// EXIF FocalLengthIn35mmFilm (tag 0xA405, in the Exif IFD that IFD0's tag 0x8769 points
/// to) from a raw EXIF chunk (a TIFF header, then IFDs), or `None` when absent or zero.
pub fn exif_focal_35mm(chunk: &[u8]) -> Option<f64> {
    let le = match chunk.get(..4)? {
        [0x49, 0x49, 42, 0] => true,
        [0x4d, 0x4d, 0, 42] => false,
        _ => return None,
    };
    let u16_at = |o: usize| -> Option<u16> {
        let b = chunk.get(o..o.checked_add(2)?)?;
        Some(if le { u16::from_le_bytes([b[0], b[1]]) } else { u16::from_be_bytes([b[0], b[1]]) })
    };
    let u32_at = |o: usize| -> Option<u32> {
        let b = chunk.get(o..o.checked_add(4)?)?;
        Some(if le { u32::from_le_bytes([b[0], b[1], b[2], b[3]]) } else { u32::from_be_bytes([b[0], b[1], b[2], b[3]]) })
    };
    // An IFD entry: tag, type, count, value (or offset); SHORT values sit in the first 2 bytes.
    let find = |ifd: usize, want: u16| -> Option<(u16, usize)> {
        let n = u16_at(ifd)? as usize;
        (0..n.min(512)).map(|i| ifd + 2 + 12 * i).find(|&e| u16_at(e) == Some(want)).and_then(|e| Some((u16_at(e + 2)?, e + 8)))
    };
    let ifd0 = u32_at(4)? as usize;
    let (_, at) = find(ifd0, 0x8769)?;
    let exif_ifd = u32_at(at)? as usize;
    let (ty, at) = find(exif_ifd, 0xA405)?;
    let v = match ty {
        3 => u16_at(at)? as f64,
        4 => u32_at(at)? as f64,
        _ => return None,
    };
    (v > 0.0).then_some(v)
}

/// Reads an image file as greyscale.
pub fn load_gray(path: &Path) -> Result<image::GrayImage> {
    Ok(image::DynamicImage::ImageRgb8(load_rgb(path)?).to_luma8())
}
