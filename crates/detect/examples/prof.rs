fn main() {
    let det = wildhand_detect::Detector::open(&wildhand_detect::models::default_dir(), false).unwrap();
    let img = image::open("/work/shared/reference/wild/image_1.jpg").unwrap().to_rgb8();
    let pi = wildhand_detect::pipeline::warp(&img, &wildhand_detect::pipeline::letterbox(&img), 192);
    let li = wildhand_detect::pipeline::warp(&img, &wildhand_detect::pipeline::letterbox(&img), 224);
    for _ in 0..3 { det.run_palm(&pi).unwrap(); det.run_landmark(&li).unwrap(); }
}
