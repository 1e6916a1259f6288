//! The landmark model's relative-depth noise: the measurement gives back the parameters
//! that drew the data, the stream draws depth only where the model has a depth part and
//! leaves every 2D number as it was, and a streamed depth follows the hand's true depth
//! by the model's slope, through the crop and for either side.

use wildhand_data::K;
use wildhand_data::noise::{DepthNoise, KeypointNoise, centred, measure_depth};
use wildhand_data::stream::{StreamOptions, sample, view_sample};
use wildhand_model::keypoints::box_side;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

/// A model with a quarter of its hands reversed: slopes from -0.4 to 0.8, a per-joint bias
/// about zero, per-joint sizes from 0.01 to 0.03 box sides.
fn depth_noise() -> DepthNoise {
    let slope = (0..21).map(|k| if k < 5 { -0.4 + 0.08 * k as f64 } else { 0.1 + 0.7 * (k - 5) as f64 / 15.0 }).collect();
    let raw: Vec<f64> = (0..K).map(|i| 0.01 * ((i % 4) as f64 - 1.5)).collect();
    let m = raw.iter().sum::<f64>() / K as f64;
    DepthNoise { slope, bias: raw.iter().map(|b| b - m).collect(), joint: (0..K).map(|i| 0.01 + 0.001 * i as f64).collect() }
}

/// 21 true relative depths (pixels) of a hand whose box is `side` pixels: a spread of about
/// a third of the box, and an offset the measurement must ignore.
fn depths(rng: &mut SplitMix64, side: f64) -> [f64; K] {
    let off = rng.range(-500.0, 500.0);
    std::array::from_fn(|_| off + side * 0.3 * rng.normal())
}

#[test]
fn measure_depth_recovers_the_slopes_biases_and_sizes_that_drew_the_data() {
    let truth = depth_noise();
    let mut rng = SplitMix64::new(5);
    let hands: Vec<([f64; K], [f64; K], f64)> = (0..6000)
        .map(|_| {
            let side = rng.range(40.0, 400.0);
            let t = depths(&mut rng, side);
            (t, truth.apply(&t, side, &mut rng), side)
        })
        .collect();
    let m = measure_depth(&hands).unwrap();
    m.validate().unwrap();
    // Each hand's slope is estimated through its joints' noise (about 0.02 / (0.3 sqrt 21)
    // = 0.015 here), which blurs the quantiles by about as much.
    for (k, (a, b)) in m.slope.iter().zip(&truth.slope).enumerate() {
        let tol = if k == 0 || k == 20 { 0.08 } else { 0.04 };
        assert!((a - b).abs() < tol, "slope quantile {k}: {a} vs {b}");
    }
    for i in 0..K {
        assert!((m.bias[i] - truth.bias[i]).abs() < 0.003, "bias {i}: {} vs {}", m.bias[i], truth.bias[i]);
        assert!((m.joint[i] - truth.joint[i]).abs() < 0.15 * truth.joint[i], "size {i}: {} vs {}", m.joint[i], truth.joint[i]);
    }
    // A quarter of the slopes are negative, and so a quarter of the quantiles.
    let reversed = m.slope.iter().filter(|a| **a < 0.0).count();
    assert!((4..=6).contains(&reversed), "{reversed} negative quantiles");
    assert!(measure_depth(&[]).is_none());
}

#[test]
fn applied_depth_is_centred_scales_with_the_box_and_is_exact_without_noise() {
    let exact = DepthNoise { slope: vec![1.0, 1.0], bias: vec![0.0; K], joint: vec![0.0; K] };
    let mut rng = SplitMix64::new(9);
    let t = depths(&mut rng, 100.0);
    let d = exact.apply(&t, 100.0, &mut rng);
    let c = centred(&t);
    for i in 0..K {
        assert!((d[i] - c[i]).abs() < 1e-9, "{i}: {} vs {}", d[i], c[i]);
    }
    // The same draw of a hand twice the size is twice the depth.
    let n = depth_noise();
    let t2 = t.map(|z| 2.0 * z);
    let (a, b) = (n.apply(&t, 100.0, &mut SplitMix64::new(1)), n.apply(&t2, 200.0, &mut SplitMix64::new(1)));
    for i in 0..K {
        assert!((b[i] - 2.0 * a[i]).abs() < 1e-9);
    }
    assert!(a.iter().sum::<f64>().abs() < 1e-9);
}

#[test]
fn bad_depth_parts_are_refused_by_name() {
    let mut n = depth_noise();
    n.slope.swap(0, 20);
    assert!(n.validate().unwrap_err().to_string().contains("ascend"));
    let mut n = depth_noise();
    n.joint[3] = f64::NAN;
    let k = KeypointNoise { depth: Some(n), ..Default::default() };
    assert!(k.validate().unwrap_err().to_string().contains("'depth'"));
    let n = DepthNoise { slope: vec![0.5], ..depth_noise() };
    assert!(n.validate().is_err());
}

#[test]
fn the_stream_draws_depth_beside_unchanged_2d_and_it_follows_the_true_depth() {
    let m = model();
    let plain = StreamOptions { noise: KeypointNoise { joint: vec![0.03; K], ..Default::default() }, ..Default::default() };
    let exact = DepthNoise { slope: vec![0.5, 0.5], bias: vec![0.0; K], joint: vec![0.0; K] };
    let with = StreamOptions { noise: KeypointNoise { depth: Some(exact), ..plain.noise.clone() }, ..plain.clone() };
    let mut sides = [0, 0];
    for seed in 0..60u64 {
        let (a, b) = (view_sample(&m, &plain, 10, seed).unwrap(), view_sample(&m, &with, 10, seed).unwrap());
        assert!(a.depth.is_none());
        // Every 2D number is the same draw.
        assert_eq!(a.observed, b.observed);
        assert_eq!(a.joints2d, b.joints2d);
        // Half the true depth in view pixels (s R J's z), about its mean: the camera's z
        // is the same for a mirrored left hand.
        let d = b.depth.unwrap();
        let z: [f64; K] = std::array::from_fn(|i| b.s * b.joints3d[i][2]);
        let zc = centred(&z);
        for i in 0..K {
            assert!((d[i] - 0.5 * zc[i]).abs() < 1e-9, "seed {seed} joint {i}");
        }
        sides[b.is_left as usize] += 1;
        // In the crop it scales as the keypoints do: by the crop's side over the observed
        // keypoints' box, times 1 / 2.2.
        if let Some(s) = sample(&m, &with, 10, 64, seed).unwrap() {
            let vis: Vec<[f64; 2]> = b.observed.iter().zip(&b.confidence).filter(|(_, c)| **c > 0.0).map(|(p, _)| *p).collect();
            let k = 64.0 / (2.2 * box_side(&vis));
            let sd = s.depth.unwrap();
            for i in 0..K {
                assert!((sd[i] - k * d[i]).abs() < 1e-9 * d[i].abs().max(1.0), "seed {seed} joint {i}: {} vs {}", sd[i], k * d[i]);
            }
        }
    }
    assert!(sides[0] > 15 && sides[1] > 15, "{sides:?}");
}
