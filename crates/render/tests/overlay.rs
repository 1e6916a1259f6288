//! The overlays' layout and their independence from the thread count.

use wildhand_render::overlay::{Drawn, hands_views};

/// A cube of side `a` centred at `c` (metres), as 12 outward triangles.
fn cube(c: [f64; 3], a: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let v: Vec<[f64; 3]> = (0..8).map(|i| [c[0] + a * ((i & 1) as f64 - 0.5), c[1] + a * ((i >> 1 & 1) as f64 - 0.5), c[2] + a * ((i >> 2 & 1) as f64 - 0.5)]).collect();
    let f = vec![[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]];
    (v, f)
}

/// Two hands' rows of four panels, in the hands' order, the same whether drawn on one
/// thread or across two.
#[test]
fn views_are_laid_out_by_hand_and_do_not_depend_on_the_threads() {
    let img = image::RgbImage::from_fn(160, 120, |x, y| image::Rgb([(x % 256) as u8, (y * 2) as u8, 60]));
    let (va, fa) = cube([0.0, 0.0, 0.5], 0.08);
    let (vb, fb) = cube([0.02, -0.01, 0.5], 0.05);
    let joints = [[40.0, 40.0], [60.0, 70.0]];
    let hands = [
        Drawn { vertices: &va, faces: &fa, s: 300.0, t: [40.0, 50.0], joints2d: &joints, label: "1 right".into() },
        Drawn { vertices: &vb, faces: &fb, s: 300.0, t: [110.0, 60.0], joints2d: &joints, label: "2 left".into() },
    ];
    let on = |t: usize| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap().install(|| hands_views(&img, &hands, 64));
    let (one, two) = (on(1), on(2));
    assert!(one == two, "the same pixels on one thread and on two");
    // Four 64-pixel panels a row; a row per hand, each followed by half a 12-pixel band.
    assert_eq!(one.dimensions(), (4 * 64, 2 * (64 + 6)));
    // Each row is its own hand's: the same pixels as that hand's views alone (whose first
    // panels, the photo around each hand, differ).
    let row = |img: &image::RgbImage, y: u32| image::imageops::crop_imm(img, 0, y, 256, 64).to_image();
    for (k, h) in hands.iter().enumerate() {
        let alone = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| hands_views(&img, std::slice::from_ref(h), 64));
        // The row's own label names its hand; the rest of the row is the hand's alone.
        let (mine, solo) = (row(&one, 70 * k as u32), row(&alone, 0));
        let below_labels = |r: &image::RgbImage| image::imageops::crop_imm(r, 0, 20, 256, 44).to_image();
        assert!(below_labels(&mine) == below_labels(&solo), "hand {k}'s row is its own views");
    }
    assert!(row(&one, 0) != row(&one, 70), "the two rows differ");
}
