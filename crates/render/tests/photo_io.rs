//! Photos as a viewer shows them: EXIF orientation applied, the 35 mm focal length read
//! from a hand-built EXIF block spliced into a JPEG; and the label font.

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
        assert_eq!(wildhand_render::exif_focal_35mm(&exif_chunk(little, 1, 26)), Some(26.0));
        assert_eq!(wildhand_render::exif_focal_35mm(&exif_chunk(little, 1, 0)), None, "zero means unknown");
    }
    // Truncated before the value's last byte (at 48..50), or foreign bytes: nothing, no panic.
    let c = exif_chunk(true, 1, 26);
    for n in 0..50 {
        assert_eq!(wildhand_render::exif_focal_35mm(&c[..n]), None, "truncated at {n}");
    }
    assert_eq!(wildhand_render::exif_focal_35mm(b"not a tiff header at all"), None);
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
    let p = wildhand_render::load_photo(&path).unwrap();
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
        let got = wildhand_render::load_rgb(&path).unwrap();
        assert_eq!((got.width(), got.height()), (w, h), "{name}");
        assert!(got.as_raw() == want.as_raw(), "{name}: pixels differ from the library's decode");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn labels_draw_their_glyphs() {
    // 'I' is a bar of 3 + 5 x 1 + 3 = 11 cells; at scale 2 that is 44 pixels.
    let mut img = image::RgbImage::new(40, 20);
    wildhand_render::draw::text(&mut img, 1, 1, "I", 2, [255, 255, 255]);
    assert_eq!(img.pixels().filter(|p| p.0[0] == 255).count(), 44);
    assert_eq!(wildhand_render::draw::text_width("hand 1", 2), (6 * 6 - 1) * 2);
    // Lower case draws as capitals.
    let mut a = image::RgbImage::new(40, 20);
    let mut b = image::RgbImage::new(40, 20);
    wildhand_render::draw::text(&mut a, 0, 0, "side", 1, [255, 0, 0]);
    wildhand_render::draw::text(&mut b, 0, 0, "SIDE", 1, [255, 0, 0]);
    assert_eq!(a, b);
}
