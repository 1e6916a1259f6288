//! The label font.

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
