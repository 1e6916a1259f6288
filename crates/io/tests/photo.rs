//! Photos as a viewer shows them: EXIF orientation applied, the 35 mm focal length read
//! from a hand-built EXIF block spliced into a JPEG; pixels as the image library decodes
//! them; and bytes that are not a whole photo refused, naming what they are.

/// A TIFF-form EXIF chunk: IFD0 with Orientation (0x0112) and the Exif IFD pointer
/// (0x8769); the Exif IFD with FocalLengthIn35mmFilm (0xA405).
fn exif_chunk(little: bool, orientation: u16, focal35: u16) -> Vec<u8> {
    let w16 = |v: u16| if little { v.to_le_bytes().to_vec() } else { v.to_be_bytes().to_vec() };
    let w32 = |v: u32| if little { v.to_le_bytes().to_vec() } else { v.to_be_bytes().to_vec() };
    let mut b = if little { vec![0x49, 0x49, 42, 0] } else { vec![0x4d, 0x4d, 0, 42] };
    b.extend(w32(8));
    // IFD0 at 8: two entries (2 + 2 * 12 bytes), then the next-IFD offset (4): ends at 38.
    b.extend(w16(2));
    b.extend(w16(0x0112));
    b.extend(w16(3));
    b.extend(w32(1));
    b.extend(w16(orientation));
    b.extend(w16(0));
    b.extend(w16(0x8769));
    b.extend(w16(4));
    b.extend(w32(1));
    b.extend(w32(38));
    b.extend(w32(0));
    // The Exif IFD at 38.
    b.extend(w16(1));
    b.extend(w16(0xA405));
    b.extend(w16(3));
    b.extend(w32(1));
    b.extend(w16(focal35));
    b.extend(w16(0));
    b.extend(w32(0));
    b
}

#[test]
fn focal_length_is_read_in_both_byte_orders() {
    for little in [true, false] {
        assert_eq!(wildhand_io::photo::exif_focal_35mm(&exif_chunk(little, 1, 26)), Some(26.0));
        assert_eq!(wildhand_io::photo::exif_focal_35mm(&exif_chunk(little, 1, 0)), None, "zero means unknown");
    }
    // Truncated before the value's last byte (at 48..50), or foreign bytes: nothing, no panic.
    let c = exif_chunk(true, 1, 26);
    for n in 0..50 {
        assert_eq!(wildhand_io::photo::exif_focal_35mm(&c[..n]), None, "truncated at {n}");
    }
    assert_eq!(wildhand_io::photo::exif_focal_35mm(b"not a tiff header at all"), None);
}

#[test]
fn a_jpeg_is_turned_upright_by_its_orientation() {
    // A 4 x 2 JPEG whose left half is white; orientation 6 means "rotate 90 degrees
    // clockwise to view", so the upright photo is 2 x 4 with the white half on top.
    let img = image::RgbImage::from_fn(16, 8, |x, _| if x < 8 { image::Rgb([255, 255, 255]) } else { image::Rgb([0, 0, 0]) });
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95).encode_image(&img).unwrap();
    let chunk = exif_chunk(false, 6, 52);
    let mut app1 = vec![0xFF, 0xE1];
    app1.extend(((chunk.len() + 8) as u16).to_be_bytes());
    app1.extend(b"Exif\0\0");
    app1.extend(&chunk);
    let mut file = jpeg[..2].to_vec();
    file.extend(app1);
    file.extend(&jpeg[2..]);
    let dir = std::env::temp_dir().join(format!("wildhand-exif-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("turned.jpg");
    std::fs::write(&path, &file).unwrap();
    let p = wildhand_io::photo::load_photo(&path).unwrap();
    assert_eq!((p.image.width(), p.image.height()), (8, 16));
    assert!(p.image.get_pixel(4, 2).0[0] > 200 && p.image.get_pixel(4, 13).0[0] < 50, "white on top");
    assert_eq!(p.focal_35mm, Some(52.0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A photo read from a file gives exactly the pixels the image library decodes from its
/// bytes, turned to RGB: an RGB JPEG large enough to span whole 2 MiB pages, a grey JPEG
/// and an RGBA PNG (a faster decode path, as was tried, must keep this).
#[test]
fn photos_decode_to_the_image_librarys_own_pixels() {
    let (w, h) = (1280u32, 720u32);
    let rgb = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7 + y) as u8, (y * 3) as u8, ((x ^ y) * 5) as u8]));
    let dir = std::env::temp_dir().join(format!("wildhand-decode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = vec![];
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&rgb).unwrap();
    files.push(("rgb.jpg", jpeg));
    let mut grey = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut grey, 90).encode_image(&image::DynamicImage::ImageRgb8(rgb.clone()).to_luma8()).unwrap();
    files.push(("grey.jpg", grey));
    let mut png = std::io::Cursor::new(vec![]);
    image::DynamicImage::ImageRgb8(rgb.clone()).to_rgba8().write_to(&mut png, image::ImageFormat::Png).unwrap();
    files.push(("rgba.png", png.into_inner()));
    for (name, bytes) in files {
        let path = dir.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let want = image::load_from_memory(&bytes).unwrap().to_rgb8();
        let got = wildhand_io::photo::load_rgb(&path).unwrap();
        assert_eq!((got.width(), got.height()), (w, h), "{name}");
        assert!(got.as_raw() == want.as_raw(), "{name}: pixels differ from the library's decode");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bytes_that_are_not_a_whole_photo_are_refused_by_name() {
    let name = std::path::Path::new("upload.jpg");
    let why = |bytes: &[u8]| wildhand_io::photo::decode_photo(bytes, name).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(why(b"").contains("upload.jpg: not a JPEG or PNG image (it is empty"), "{}", why(b""));
    assert!(why(b"hello, this is text\n").contains("it looks like text"), "{}", why(b"hello"));
    assert!(why(b"GIF89a\x01\x00\x01\x00").contains("Gif"), "{}", why(b"GIF89a"));
    // A JPEG cut off before its end-of-image marker is refused, not filled with grey.
    let img = image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([x as u8 * 4, y as u8 * 4, 0]));
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&img).unwrap();
    assert!(why(&jpeg[..jpeg.len() / 2]).contains("truncated"), "{}", why(&jpeg[..jpeg.len() / 2]));
    // The whole file decodes, from bytes as from a file; what the name says does not matter.
    let whole = wildhand_io::photo::decode_photo(&jpeg, std::path::Path::new("x.png")).unwrap();
    assert_eq!(whole.image.dimensions(), (64, 64));
    assert_eq!(whole.focal_35mm, None);
}

#[test]
fn png_writing_round_trips_the_pixels() {
    let dir = std::env::temp_dir().join(format!("wildhand-io-png-{}", std::process::id()));
    let rgb = image::RgbImage::from_fn(33, 17, |x, y| image::Rgb([(x * 7) as u8, (y * 13) as u8, (x ^ y) as u8]));
    let grey = image::GrayImage::from_fn(9, 5, |x, y| image::Luma([(x * 20 + y) as u8]));
    wildhand_io::photo::save_png(&rgb, &dir.join("a/rgb.png")).unwrap();
    wildhand_io::photo::save_png_gray(&grey, &dir.join("grey.png")).unwrap();
    assert_eq!(image::open(dir.join("a/rgb.png")).unwrap().to_rgb8(), rgb);
    assert_eq!(image::open(dir.join("grey.png")).unwrap().to_luma8(), grey);
    // JPEG is lossy: near, not equal, and the quality is honoured (higher is larger).
    let smooth = image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([(x * 4) as u8, (y * 4) as u8, 128]));
    let (lo, hi) = (wildhand_io::photo::jpeg(&smooth, 30), wildhand_io::photo::jpeg(&smooth, 95));
    assert!(lo.len() < hi.len(), "{} vs {}", lo.len(), hi.len());
    let back = image::load_from_memory(&hi).unwrap().to_rgb8();
    let err = back.as_raw().iter().zip(smooth.as_raw()).map(|(a, b)| (*a as i32 - *b as i32).abs()).max().unwrap();
    assert!(err <= 8, "largest JPEG error {err}");
    let _ = std::fs::remove_dir_all(&dir);
}
