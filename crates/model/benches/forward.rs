//! Forward-function and Jacobian speed, on the built-in hand (`forward_builtin_*`: its pose
//! correctives are sparse, as it was built) and on the same hand with dense correctives
//! filled in as the official MANO files have them (`forward_builtin-dense_*`: the case to
//! compare with MANO's cost). `scripts/bench_smplx.py` times smplx on the same machine and
//! prints the ratios against these figures.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Output, Params, PoseConfig, Real, builtin};

fn inputs<T: Real>(n: usize) -> (Vec<T>, Vec<T>, Vec<T>) {
    let mut rng = SplitMix64::new(1);
    let mut draw = |k: usize| (0..k).map(|_| T::of(rng.normal())).collect::<Vec<T>>();
    (draw(10 * n), draw(10 * n), draw(3 * n))
}

fn forward<T: Real>(c: &mut Criterion, name: &str, dense: bool) {
    let mut data = builtin::builtin_right().clone();
    if dense {
        // Dense pose correctives, as the official MANO files have.
        let mut rng = SplitMix64::new(3);
        data.posedirs.iter_mut().for_each(|x| *x = 1e-3 * rng.normal());
    }
    let nonzero = data.posedirs.iter().filter(|x| **x != 0.0).count();
    eprintln!("forward_{name}: the built-in hand, {} vertices, {nonzero} of {} pose-corrective values non-zero", data.num_vertices(), data.posedirs.len());
    let model = HandModel::<T>::new(data).unwrap();
    let cfg = PoseConfig::default();
    for n in [1usize, 1024] {
        let (b, p, o) = inputs::<T>(n);
        let params = Params { betas: &b, pose: &p, global_orient: &o };
        let mut out = Output::default();
        c.bench_function(&format!("forward_{name}_b{n}"), |bench| {
            bench.iter(|| {
                model.forward_into(&cfg, black_box(&params), &mut out).unwrap();
                black_box(&out.vertices);
            })
        });
    }
}

fn benches(c: &mut Criterion) {
    forward::<f32>(c, "builtin_f32", false);
    forward::<f64>(c, "builtin_f64", false);
    forward::<f32>(c, "builtin-dense_f32", true);
    let model = HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let (b, p, o) = inputs::<f64>(1);
    let params = Params { betas: &b, pose: &p, global_orient: &o };
    c.bench_function("keypoint_jacobian_f64", |bench| bench.iter(|| black_box(model.keypoint_jacobian(&PoseConfig::default(), black_box(&params)).unwrap())));
    // The fit's refinement: all 45 PCA components.
    let p45: Vec<f64> = (0..45).map(|k| if k < 10 { p[k] } else { 0.1 * p[k % 10] }).collect();
    let params45 = Params { betas: &b, pose: &p45, global_orient: &o };
    let cfg45 = PoseConfig { space: wildhand_model::PoseSpace::Pca(45), flat_hand_mean: false };
    c.bench_function("keypoint_jacobian_pca45_f64", |bench| bench.iter(|| black_box(model.keypoint_jacobian(&cfg45, black_box(&params45)).unwrap())));
}

criterion_group!(name = group; config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4)); targets = benches);
criterion_main!(group);
