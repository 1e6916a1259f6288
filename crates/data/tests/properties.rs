//! Property tests of the numeric inputs a user gives: keypoint JSON (CMU hand_labels and
//! OpenPose) and `labels.jsonl` lines. A seeded stream of valid documents is mutated: numbers
//! drawn from a hostile set (huge, tiny, negative, 1e300, 1e999, just over the limits),
//! values of the wrong type, lists of the wrong length, missing keys, truncated or corrupted
//! text. The property: a parse never panics, fails with one line, or gives values that are
//! all finite and within the documented bounds (keypoints within a million pixels, 3D points
//! within a kilometre, positive focal lengths and scales). `WILDHAND_PROPERTY_CASES` sets the
//! number of cases (2000 each by default; the note of the hardening issue gives a long run).

use serde_json::{Value, json};
use wildhand_data::labels::LabelLine;
use wildhand_model::keypoint_file::{Keypoints2d, MAX_PIXELS};
use wildhand_model::rng::SplitMix64;

fn cases() -> usize {
    std::env::var("WILDHAND_PROPERTY_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(2000)
}

fn pick(rng: &mut SplitMix64, n: usize) -> usize {
    (rng.uniform() * n as f64) as usize % n
}

/// A number a file might hold: ordinary, or one from the hostile set.
fn number(rng: &mut SplitMix64) -> Value {
    const HOSTILE: [&str; 14] = ["0", "-0.0", "1e300", "-1e300", "1e-300", "1000000.5", "-1000001", "1e999", "-1e999", "1001", "-5", "1e12", "0.0000001", "123456789012345678901234567890"];
    if rng.uniform() < 0.7 {
        json!(rng.uniform() * 400.0)
    } else {
        // Some of these are not valid JSON numbers for serde (1e999): as text they test the
        // parser, as Values they become strings.
        let t = HOSTILE[pick(rng, HOSTILE.len())];
        serde_json::from_str(t).unwrap_or(Value::String(t.into()))
    }
}

/// A value of some wrong type.
fn wrong(rng: &mut SplitMix64) -> Value {
    match pick(rng, 6) {
        0 => Value::Null,
        1 => json!("12"),
        2 => json!(true),
        3 => json!([]),
        4 => json!({"x": 1}),
        _ => json!([[1, 2], [3]]),
    }
}

/// Mutates a document in place: a number, a type, a length or a key.
fn mutate(v: &mut Value, rng: &mut SplitMix64, depth: usize) {
    match v {
        Value::Array(a) if !a.is_empty() => match pick(rng, 5) {
            0 => {
                a.pop();
            }
            1 => a.push(number(rng)),
            _ => {
                let i = pick(rng, a.len());
                mutate(&mut a[i], rng, depth + 1)
            }
        },
        Value::Object(o) if !o.is_empty() => {
            let keys: Vec<String> = o.keys().cloned().collect();
            let k = &keys[pick(rng, keys.len())];
            match pick(rng, 6) {
                0 => {
                    o.remove(k);
                }
                1 => {
                    o.insert(k.clone(), wrong(rng));
                }
                _ => mutate(o.get_mut(k).expect("key"), rng, depth + 1),
            }
        }
        _ if depth > 0 && rng.uniform() < 0.3 => *v = wrong(rng),
        _ => *v = number(rng),
    }
}

/// The document's text, sometimes damaged: truncated, or a byte replaced.
fn text(v: &Value, rng: &mut SplitMix64) -> String {
    let mut s = v.to_string();
    match pick(rng, 10) {
        0 => s.truncate(pick(rng, s.len().max(1))),
        1 if !s.is_empty() => {
            let i = pick(rng, s.len());
            if s.is_char_boundary(i) && s.is_char_boundary(i + 1) {
                s.replace_range(i..i + 1, ["]", "\"", ",", "9", "e", "-"][pick(rng, 6)]);
            }
        }
        _ => {}
    }
    s
}

fn one_line(e: &str) {
    assert!(!e.is_empty() && !e.contains('\n'), "error not one line: {e:?}");
}

fn check_keypoints(k: &Keypoints2d, what: &str) {
    for (p, c) in k.points.iter().zip(&k.confidence) {
        assert!(p.iter().all(|x| x.is_finite() && x.abs() <= MAX_PIXELS), "{what}: {p:?}");
        assert!((0.0..=1.0).contains(c), "{what}: confidence {c}");
    }
}

#[test]
fn keypoint_json_parses_to_bounded_values_or_one_line_errors() {
    let mut rng = SplitMix64::new(11);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..cases() {
        let cmu = rng.uniform() < 0.5;
        let mut v = if cmu {
            json!({"hand_pts": (0..21).map(|i| json!([100.0 + i as f64, 50.0 + 2.0 * i as f64, 1])).collect::<Vec<_>>(), "is_left": 0})
        } else {
            json!({"people": [{"hand_right_keypoints_2d": (0..63).map(|i| json!(10.0 + i as f64)).collect::<Vec<_>>()}]})
        };
        for _ in 0..1 + pick(&mut rng, 3) {
            mutate(&mut v, &mut rng, 0);
        }
        let t = text(&v, &mut rng);
        let parsed = serde_json::from_str::<Value>(&t).map_err(|e| e.to_string()).and_then(|v| Keypoints2d::from_json(&v));
        match parsed {
            Ok(k) => {
                check_keypoints(&k, &format!("case {case}: {t}"));
                ok += 1;
            }
            Err(e) => {
                one_line(&e);
                refused += 1;
            }
        }
    }
    assert!(ok > 0 && refused > 0, "the generator reaches both outcomes: {ok} accepted, {refused} refused");
}

#[test]
fn label_lines_parse_to_bounded_values_or_one_line_errors() {
    let mut rng = SplitMix64::new(12);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..cases() {
        let mut v = json!({
            "image": "images/000000.png",
            "joints2d": (0..21).map(|i| json!([100.0 + i as f64, 50.0 + i as f64])).collect::<Vec<_>>(),
            "joints3d": (0..21).map(|i| json!([0.01 * i as f64, 0.0, 0.5])).collect::<Vec<_>>(),
            "visible": (0..21).map(|_| json!(1)).collect::<Vec<_>>(),
            "betas": [0.0, 0.1], "pose": [0.5, -0.5], "rot": [0.1, 0.2, 0.3], "t": [100.0, 120.0], "s": 900.0,
            "intrinsics": [500.0, 500.0, 160.0, 160.0], "is_left": false,
        });
        for _ in 0..1 + pick(&mut rng, 3) {
            mutate(&mut v, &mut rng, 0);
        }
        let t = text(&v, &mut rng);
        match LabelLine::parse(&t) {
            Ok(l) => {
                let what = format!("case {case}: {t}");
                let vis = l.confidences();
                for (p, c) in l.joints2d.iter().flatten().zip(&vis) {
                    assert!(*c <= 0.0 || p.iter().all(|x| x.is_finite() && x.abs() <= MAX_PIXELS), "{what}");
                }
                assert!(vis.iter().all(|c| c.is_finite()), "{what}");
                assert!(l.joints3d.iter().flatten().flatten().all(|x| x.is_finite() && x.abs() <= 1e3), "{what}");
                assert!(l.intrinsics.is_none_or(|k| k.iter().all(|x| x.is_finite() && x.abs() <= 1e7) && k[0] > 0.0 && k[1] > 0.0), "{what}");
                assert!(l.s.is_none_or(|s| s.is_finite() && s > 0.0), "{what}");
                for v in [l.betas.as_deref(), l.pose.as_deref(), l.rot.as_ref().map(|r| &r[..]), l.t.as_ref().map(|t| &t[..])].into_iter().flatten() {
                    assert!(v.iter().all(|x| x.is_finite() && x.abs() <= 1e6), "{what}");
                }
                if let Ok(k) = l.keypoints() {
                    check_keypoints(&k, &what);
                }
                ok += 1;
            }
            Err(e) => {
                one_line(&e);
                refused += 1;
            }
        }
    }
    assert!(ok > 0 && refused > 0, "the generator reaches both outcomes: {ok} accepted, {refused} refused");
}
