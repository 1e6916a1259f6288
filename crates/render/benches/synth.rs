//! Synthetic images per second: 320 x 320, rendered with 2x2 supersampling, PNG-encoded
//! (image and mask), on all cores, as `wildhand synth` makes them (without the disk).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use std::hint::black_box;
use wildhand_io::photo::{png_gray, png_rgb};
use wildhand_model::{HandModel, builtin};
use wildhand_render::synth::{Backgrounds, SynthOptions, sample};

fn benches(c: &mut Criterion) {
    let model = HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/backgrounds");
    // The procedural backgrounds always run; the photo case needs the reference photos and
    // says so when they are missing, rather than timing procedural ones under its name.
    let photos = match Backgrounds::from_dir(&dir) {
        Ok(b) => Some(b),
        Err(e) => {
            eprintln!("synth bench: the photos case is not run: {e} (the reference folder beside the repository holds them)");
            None
        }
    };
    let opt = SynthOptions::default();
    let mut g = c.benchmark_group("synth");
    g.throughput(Throughput::Elements(64));
    g.sample_size(10);
    for (name, bg) in [("procedural", Some(Backgrounds::Procedural)), ("photos", photos)] {
        let Some(bg) = bg else { continue };
        g.bench_function(format!("{name}_320px_png_x64"), |b| {
            b.iter(|| {
                (0..64u64).into_par_iter().for_each(|i| {
                    let s = sample(&model, &bg, &opt, i).unwrap();
                    black_box((png_rgb(&s.image), png_gray(&s.mask)));
                })
            })
        });
    }
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
