//! The 2D fit's speed on the built-in hand, on synthetic keypoints (noise and dropped
//! points as `wildhand bench fit2d` draws them):
//! - `fit2d_from_start`: a start near the truth, as the network gives one, probed and then
//!   solved to convergence in the search space and refined in all 45 components
//!   (`Fitter::fit_from_first`, what `wildhand fit2d` runs after the network);
//! - `fit2d_search`: the 32-hypothesis search from no start (`Fitter::fit`, the fallback).
//!
//! Each iteration fits four cases.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wildhand_fit::synthetic::{CaseOptions, case};
use wildhand_fit::{Camera, FitOptions, Fitter};
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, PoseConfig, builtin};

fn benches(c: &mut Criterion) {
    let model = HandModel::<f64>::new(builtin::builtin_right().clone()).expect("the built-in hand");
    let fitter = Fitter::new(&model, FitOptions::default()).expect("the default fit");
    let cfg = PoseConfig::default();
    let mut rng = SplitMix64::new(7);
    let cases: Vec<_> = (0..4).map(|_| case(&model, &cfg, &CaseOptions { pose_range: 1.0, ..CaseOptions::default() }, &mut rng)).collect();
    // Starts off the truth by about a network's error.
    let starts: Vec<Vec<(Camera, Vec<f64>, Vec<f64>)>> = cases
        .iter()
        .map(|k| {
            let cam = Camera {
                rot: std::array::from_fn(|i| k.camera.rot[i] + 0.1 * rng.normal()),
                t: [k.camera.t[0] + 3.0 * rng.normal(), k.camera.t[1] + 3.0 * rng.normal()],
                s: k.camera.s * (1.0 + 0.05 * rng.normal()),
            };
            let pose = k.pose.iter().map(|p| p + 0.3 * rng.normal()).collect();
            vec![(cam, vec![0.0; k.betas.len()], pose)]
        })
        .collect();
    c.bench_function("fit2d_from_start_x4", |b| {
        b.iter(|| {
            for (k, s) in cases.iter().zip(&starts) {
                black_box(fitter.fit_from_first(black_box(&k.observation), s, 0.2).expect("a fit"));
            }
        })
    });
    c.bench_function("fit2d_search_x4", |b| {
        b.iter(|| {
            for k in &cases {
                black_box(fitter.fit(black_box(&k.observation)).expect("a fit"));
            }
        })
    });
}

criterion_group!(name = group; config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(6)); targets = benches);
criterion_main!(group);
