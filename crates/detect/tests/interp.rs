//! The interpreter's operators against direct, independent computations on small random
//! tensors, and the parser on damaged files (errors, never panics).

use wildhand_detect::interp::{Model, Value, run};
use wildhand_detect::tflite::{Act, Graph, Node, Op, Padding, TensorInfo};
use wildhand_model::rng::SplitMix64;

fn rand(n: usize, seed: u64) -> Vec<f32> {
    let mut r = SplitMix64::new(seed);
    (0..n).map(|_| r.range(-1.0, 1.0) as f32).collect()
}

fn t(name: &str, shape: &[usize], data: Option<Vec<f32>>) -> TensorInfo {
    TensorInfo { name: name.into(), shape: shape.to_vec(), data, half: None, ints: None }
}

/// A one-operator graph: input 0, constants after, output last.
fn graph(op: Op, input: &[usize], consts: Vec<TensorInfo>, out: &[usize]) -> Graph {
    let mut tensors = vec![t("x", input, None)];
    let nc = consts.len();
    tensors.extend(consts);
    tensors.push(t("y", out, None));
    let o = tensors.len() - 1;
    Graph { tensors, nodes: vec![Node { op, inputs: (0..=nc as i32).collect(), outputs: vec![o] }], inputs: vec![0], outputs: vec![o] }
}

fn close(a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(worst <= tol, "worst difference {worst}");
}

/// TensorFlow's SAME / VALID output size and leading pad, written out again.
fn geometry(n: usize, k: usize, s: usize, d: usize, same: bool) -> (usize, isize) {
    let ek = (k - 1) * d + 1;
    if same {
        let o = n.div_ceil(s);
        let total = ((o - 1) * s + ek).saturating_sub(n);
        (o, (total / 2) as isize)
    } else {
        ((n - ek) / s + 1, 0)
    }
}

#[test]
fn conv_and_depthwise_match_direct_loops() {
    let (h, w, cin, cout) = (9, 7, 3, 5);
    for (k, s, d, same) in [(3, 1, 1, true), (3, 2, 1, true), (5, 2, 1, false), (3, 1, 2, true), (1, 1, 1, true), (2, 2, 1, true)] {
        let x = rand(h * w * cin, 1);
        let wt = rand(cout * k * k * cin, 2);
        let b = rand(cout, 3);
        let (ho, pt) = geometry(h, k, s, d, same);
        let (wo, pl) = geometry(w, k, s, d, same);
        let mut want = vec![0.0f32; ho * wo * cout];
        for oy in 0..ho {
            for ox in 0..wo {
                for co in 0..cout {
                    let mut acc = b[co];
                    for ky in 0..k {
                        for kx in 0..k {
                            let (iy, ix) = ((oy * s + ky * d) as isize - pt, (ox * s + kx * d) as isize - pl);
                            if iy < 0 || ix < 0 || iy >= h as isize || ix >= w as isize {
                                continue;
                            }
                            for ci in 0..cin {
                                acc += x[(iy as usize * w + ix as usize) * cin + ci] * wt[((co * k + ky) * k + kx) * cin + ci];
                            }
                        }
                    }
                    want[(oy * wo + ox) * cout + co] = acc.max(0.0);
                }
            }
        }
        let pad = if same { Padding::Same } else { Padding::Valid };
        let g = graph(
            Op::Conv { pad, stride: [s, s], dilation: [d, d], act: Act::Relu },
            &[1, h, w, cin],
            vec![t("w", &[cout, k, k, cin], Some(wt.clone())), t("b", &[cout], Some(b.clone()))],
            &[1, ho, wo, cout],
        );
        let got = run(&g, &[Value { data: x.clone(), shape: vec![1, h, w, cin] }]).unwrap();
        close(&got[0].data, &want, 1e-5);
        // Planned, the weights and biases live in the packed panels alone, and the model
        // still computes the same.
        let m = Model::new(g).unwrap();
        assert!(m.graph().tensors[1].data.is_none() && m.graph().tensors[2].data.is_none());
        close(&m.run(&[Value { data: x.clone(), shape: vec![1, h, w, cin] }]).unwrap()[0].data, &want, 1e-5);
        // The weights and biases stored as fp16, as TFLite files hold them: the weights are
        // packed straight from their halves and the biases widened, and the model computes
        // exactly what it does on the same values in f32. Nothing is left in fp16.
        let halves = |v: &[f32]| v.iter().map(|&x| half::f16::from_f32(x)).collect::<Vec<_>>();
        let (wh, bh) = (halves(&wt), halves(&b));
        let wide = |h: &[half::f16]| h.iter().map(|x| x.to_f32()).collect::<Vec<_>>();
        let conv = Op::Conv { pad, stride: [s, s], dilation: [d, d], act: Act::Relu };
        let f32s = graph(conv.clone(), &[1, h, w, cin], vec![t("w", &[cout, k, k, cin], Some(wide(&wh))), t("b", &[cout], Some(wide(&bh)))], &[1, ho, wo, cout]);
        let mut f16s = f32s.clone();
        f16s.tensors[1].data = None;
        f16s.tensors[1].half = Some(wh.into());
        f16s.tensors[2].data = None;
        f16s.tensors[2].half = Some(bh.into());
        let input = [Value { data: x.clone(), shape: vec![1, h, w, cin] }];
        let m16 = Model::new(f16s).unwrap();
        assert!(m16.graph().tensors.iter().all(|t| t.half.is_none()));
        assert_eq!(m16.run(&input).unwrap()[0].data, Model::new(f32s).unwrap().run(&input).unwrap()[0].data);

        // Depthwise with multiplier 2 on the same input.
        let m = 2;
        let dw = rand(k * k * cin * m, 4);
        let db = rand(cin * m, 5);
        let mut want = vec![0.0f32; ho * wo * cin * m];
        for oy in 0..ho {
            for ox in 0..wo {
                for c in 0..cin * m {
                    let mut acc = db[c];
                    for ky in 0..k {
                        for kx in 0..k {
                            let (iy, ix) = ((oy * s + ky * d) as isize - pt, (ox * s + kx * d) as isize - pl);
                            if iy >= 0 && ix >= 0 && iy < h as isize && ix < w as isize {
                                acc += x[(iy as usize * w + ix as usize) * cin + c / m] * dw[(ky * k + kx) * cin * m + c];
                            }
                        }
                    }
                    want[(oy * wo + ox) * cin * m + c] = acc.clamp(0.0, 6.0);
                }
            }
        }
        let g = graph(
            Op::Depthwise { pad, stride: [s, s], dilation: [d, d], multiplier: m, act: Act::Relu6 },
            &[1, h, w, cin],
            vec![t("w", &[1, k, k, cin * m], Some(dw)), t("b", &[cin * m], Some(db))],
            &[1, ho, wo, cin * m],
        );
        let got = run(&g, &[Value { data: x, shape: vec![1, h, w, cin] }]).unwrap();
        close(&got[0].data, &want, 1e-5);
    }
}

#[test]
fn small_operators_by_hand() {
    // Half-pixel bilinear 2x2 -> 4x4 of [[0, 1], [2, 3]]: TensorFlow gives rows
    // [0, .25, .75, 1], [.5, .75, 1.25, 1.5], [1.5, 1.75, 2.25, 2.5], [2, 2.25, 2.75, 3].
    let mut g = graph(Op::ResizeBilinear { align_corners: false, half_pixel: true }, &[1, 2, 2, 1], vec![t("size", &[2], None)], &[1, 4, 4, 1]);
    g.tensors[1].ints = Some(vec![4, 4]);
    let got = run(&g, &[Value { data: vec![0.0, 1.0, 2.0, 3.0], shape: vec![1, 2, 2, 1] }]).unwrap();
    close(&got[0].data, &[0.0, 0.25, 0.75, 1.0, 0.5, 0.75, 1.25, 1.5, 1.5, 1.75, 2.25, 2.5, 2.0, 2.25, 2.75, 3.0], 1e-6);
    // PAD one row above and a column right.
    let mut g = graph(Op::Pad, &[1, 2, 2, 1], vec![t("p", &[4, 2], None)], &[1, 3, 3, 1]);
    g.tensors[1].ints = Some(vec![0, 0, 1, 0, 0, 1, 0, 0]);
    let got = run(&g, &[Value { data: vec![1.0, 2.0, 3.0, 4.0], shape: vec![1, 2, 2, 1] }]).unwrap();
    assert_eq!(got[0].data, vec![0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 3.0, 4.0, 0.0]);
    // MEAN over H and W, keeping dims.
    let mut g = graph(Op::Mean { keep_dims: true }, &[1, 2, 2, 2], vec![t("axes", &[2], None)], &[1, 1, 1, 2]);
    g.tensors[1].ints = Some(vec![1, 2]);
    let got = run(&g, &[Value { data: vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0], shape: vec![1, 2, 2, 2] }]).unwrap();
    assert_eq!(got[0].data, vec![2.5, 25.0]);
    // PReLU with per-channel alpha.
    let g = graph(Op::Prelu, &[1, 1, 2, 2], vec![t("a", &[1, 1, 2], Some(vec![0.5, 0.1]))], &[1, 1, 2, 2]);
    let got = run(&g, &[Value { data: vec![-2.0, -2.0, 3.0, -10.0], shape: vec![1, 1, 2, 2] }]).unwrap();
    assert_eq!(got[0].data, vec![-1.0, -0.2, 3.0, -1.0]);
    // MAX_POOL 2x2 stride 2.
    let g = graph(Op::MaxPool { pad: Padding::Valid, stride: [2, 2], filter: [2, 2], act: Act::None }, &[1, 2, 4, 1], vec![], &[1, 1, 2, 1]);
    let got = run(&g, &[Value { data: vec![1.0, 5.0, -1.0, -2.0, 3.0, 2.0, -3.0, -4.0], shape: vec![1, 2, 4, 1] }]).unwrap();
    assert_eq!(got[0].data, vec![5.0, -1.0]);
    // FULLY_CONNECTED then LOGISTIC values.
    let g = graph(Op::FullyConnected { act: Act::None, keep_dims: false }, &[1, 3], vec![t("w", &[2, 3], Some(vec![1.0, 2.0, 3.0, -1.0, 0.0, 1.0])), t("b", &[2], Some(vec![0.5, -0.5]))], &[1, 2]);
    let got = run(&g, &[Value { data: vec![1.0, 1.0, 2.0], shape: vec![1, 3] }]).unwrap();
    assert_eq!(got[0].data, vec![9.5, 0.5]);
    // ADD with broadcasting of a per-channel vector.
    let g = graph(Op::Add { act: Act::None }, &[1, 1, 2, 2], vec![t("c", &[2], Some(vec![10.0, 20.0]))], &[1, 1, 2, 2]);
    let got = run(&g, &[Value { data: vec![1.0, 2.0, 3.0, 4.0], shape: vec![1, 1, 2, 2] }]).unwrap();
    assert_eq!(got[0].data, vec![11.0, 22.0, 13.0, 24.0]);
    // Degenerate shapes from a damaged model are errors, not panics.
    let g0 = graph(Op::ResizeBilinear { align_corners: false, half_pixel: true }, &[1, 0, 2, 1], vec![t("size", &[2], None)], &[1, 4, 4, 1]);
    let mut g0 = g0;
    g0.tensors[1].ints = Some(vec![4, 4]);
    assert!(run(&g0, &[Value { data: vec![], shape: vec![1, 0, 2, 1] }]).unwrap_err().to_string().contains("empty axis"));
    // A FULLY_CONNECTED with no outputs, or fewer weights than its shape says.
    for (w_shape, n) in [([0usize, 3usize], 0usize), ([2, 3], 5)] {
        let g = graph(Op::FullyConnected { act: Act::None, keep_dims: false }, &[1, 3], vec![t("w", &w_shape, Some(vec![1.0; n]))], &[1, w_shape[0]]);
        assert!(run(&g, &[Value { data: vec![1.0; 3], shape: vec![1, 3] }]).unwrap_err().to_string().contains("FULLY_CONNECTED"));
    }
    let mut gp = graph(Op::Pad, &[], vec![t("p", &[0], None)], &[]);
    gp.tensors[1].ints = Some(vec![]);
    assert!(run(&gp, &[Value { data: vec![1.0], shape: vec![] }]).is_err());
    // A wrong input size is refused by name.
    let e = run(&g, &[Value { data: vec![1.0], shape: vec![1] }]).unwrap_err().to_string();
    assert!(e.contains("\"x\""), "{e}");
}

#[test]
fn damaged_files_give_errors_not_panics() {
    assert!(Graph::parse(b"").unwrap_err().to_string().contains("TFL3"));
    assert!(Graph::parse(b"\x00\x00\x00\x00ABCD").unwrap_err().to_string().contains("TFL3"));
    // Garbage after a valid identifier: every prefix and many random buffers.
    let mut r = SplitMix64::new(9);
    for n in 8..300 {
        let mut b: Vec<u8> = (0..n).map(|_| r.next_u64() as u8).collect();
        b[4..8].copy_from_slice(b"TFL3");
        b[0..4].copy_from_slice(&((r.next_u64() % 64) as u32).to_le_bytes());
        let _ = Graph::parse(&b);
    }
}

/// BlazeFace's residual block as a graph: y = PReLU(conv1x1(x) + x), and z = PReLU(dw(x) +
/// conv(x)) whose residual is computed by an earlier node and is read again afterwards (so
/// it may not be written over). The planned model folds the additions and PReLUs into the
/// convolutions' stores; the result must equal the operators written out one by one, on
/// every thread count.
#[test]
fn fused_residual_blocks_equal_their_operators_one_by_one() {
    // More pixels than channels (threads split the rows), and fewer pixels than channels
    // over several panels of weights (threads split the panels, each writing its channels
    // of every pixel into the one output, a residual already in it).
    for (h, w, c) in [(5, 7, 20), (2, 3, 70)] {
        fused_residual_blocks(h, w, c);
    }
}

fn fused_residual_blocks(h: usize, w: usize, c: usize) {
    let x = rand(h * w * c, 11);
    let cw = rand(c * c, 12);
    let cb = rand(c, 13);
    let alpha = rand(c, 14);
    let dw = rand(9 * c, 15);
    let db = rand(c, 16);
    let s = [1, h, w, c];
    let tensors = vec![
        t("x", &s, None),                            // 0
        t("cw", &[c, 1, 1, c], Some(cw.clone())),    // 1
        t("cb", &[c], Some(cb.clone())),             // 2
        t("conv", &s, None),                         // 3
        t("sum", &s, None),                          // 4
        t("alpha", &[1, 1, c], Some(alpha.clone())), // 5
        t("y", &s, None),                            // 6
        t("dww", &[1, 3, 3, c], Some(dw.clone())),   // 7
        t("dwb", &[c], Some(db.clone())),            // 8
        t("dw", &s, None),                           // 9
        t("conv2", &s, None),                        // 10
        t("sum2", &s, None),                         // 11
        t("z", &s, None),                            // 12
        t("again", &s, None),                        // 13
    ];
    let conv = |i: i32, o: usize| Node { op: Op::Conv { pad: Padding::Same, stride: [1, 1], dilation: [1, 1], act: Act::None }, inputs: vec![i, 1, 2], outputs: vec![o] };
    let nodes = vec![
        conv(0, 3),
        Node { op: Op::Add { act: Act::None }, inputs: vec![3, 0], outputs: vec![4] },
        Node { op: Op::Prelu, inputs: vec![4, 5], outputs: vec![6] },
        Node { op: Op::Depthwise { pad: Padding::Same, stride: [1, 1], dilation: [1, 1], multiplier: 1, act: Act::None }, inputs: vec![6, 7, 8], outputs: vec![9] },
        conv(6, 10),
        Node { op: Op::Add { act: Act::Relu6 }, inputs: vec![9, 10], outputs: vec![11] },
        Node { op: Op::Prelu, inputs: vec![11, 5], outputs: vec![12] },
        Node { op: Op::Add { act: Act::None }, inputs: vec![12, 9], outputs: vec![13] },
    ];
    let g = Graph { tensors, nodes, inputs: vec![0], outputs: vec![6, 13] };
    // The same arithmetic, one operator at a time.
    let conv1 = |v: &[f32]| -> Vec<f32> {
        (0..h * w * c)
            .map(|i| {
                let (px, o) = (i / c, i % c);
                cb[o] + (0..c).map(|k| v[px * c + k] * cw[o * c + k]).sum::<f32>()
            })
            .collect()
    };
    let prelu = |v: f32, ch: usize| if v >= 0.0 { v } else { alpha[ch] * v };
    let y: Vec<f32> = conv1(&x).iter().zip(&x).enumerate().map(|(i, (a, b))| prelu(a + b, i % c)).collect();
    let mut d = vec![0.0f32; h * w * c];
    for py in 0..h {
        for px in 0..w {
            for ch in 0..c {
                let mut acc = db[ch];
                for ky in 0..3 {
                    for kx in 0..3 {
                        let (iy, ix) = (py as isize + ky as isize - 1, px as isize + kx as isize - 1);
                        if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                            acc += y[(iy as usize * w + ix as usize) * c + ch] * dw[(ky * 3 + kx) * c + ch];
                        }
                    }
                }
                d[(py * w + px) * c + ch] = acc;
            }
        }
    }
    let z: Vec<f32> = conv1(&y).iter().zip(&d).enumerate().map(|(i, (a, b))| prelu((a + b).clamp(0.0, 6.0), i % c) + b).collect();
    // Both additions after a convolution and both PReLUs are folded; the last addition (of
    // a tensor read twice) is not.
    assert_eq!(Model::new(g.clone()).unwrap().steps(), 4);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let got = pool.install(|| run(&g, &[Value { data: x.clone(), shape: s.to_vec() }])).unwrap();
        close(&got[0].data, &y, 1e-5);
        close(&got[1].data, &z, 1e-5);
    }
}

/// Two convolutions on fp16 weights (the first 40 outputs wide: more than one panel, the
/// last one partly filled), as the detector's models hold them.
fn two_convs(seed: u64) -> Graph {
    let (h, w) = (6, 5);
    let halves = |v: Vec<f32>| -> Option<wildhand_detect::tflite::Halves> { Some(v.into_iter().map(half::f16::from_f32).collect::<Vec<_>>().into()) };
    let fp16 = |name: &str, shape: &[usize], n: usize, s: u64| TensorInfo { half: halves(rand(n, s)), ..t(name, shape, None) };
    let tensors = vec![
        t("x", &[1, h, w, 3], None),
        fp16("w1", &[40, 3, 3, 3], 40 * 27, seed),
        t("b1", &[40], Some(rand(40, seed + 1))),
        t("y1", &[1, h, w, 40], None),
        fp16("w2", &[20, 1, 1, 40], 20 * 40, seed + 2),
        t("b2", &[20], Some(rand(20, seed + 3))),
        t("y2", &[1, h, w, 20], None),
    ];
    let conv = |inputs: Vec<i32>, o: usize| Node { op: Op::Conv { pad: Padding::Same, stride: [1, 1], dilation: [1, 1], act: Act::Relu }, inputs, outputs: vec![o] };
    Graph { tensors, nodes: vec![conv(vec![0, 1, 2], 3), conv(vec![3, 4, 5], 6)], inputs: vec![0], outputs: vec![6] }
}

/// The detector's pack cache: panels written by one process and mapped by the next plan the
/// same model, bit for bit; a file of another model's hash, a truncated or damaged file,
/// and panels of another model's weights under the right hash are all passed over and
/// packed afresh.
#[test]
fn packed_weights_cached_on_disk_give_the_same_model() {
    use wildhand_detect::kernels::level;
    use wildhand_detect::pack_cache::{PackCache, model_hash};
    let dir = std::env::temp_dir().join(format!("wildhand-pack-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let x = [Value { data: rand(6 * 5 * 3, 9), shape: vec![1, 6, 5, 3] }];
    let fresh = Model::new(two_convs(1)).unwrap();
    let want = fresh.run(&x).unwrap();
    assert_eq!(fresh.packs().len(), 2);
    assert!(fresh.packs().iter().all(|p| !p.is_shared()));

    let hash = model_hash(b"the model file's bytes");
    let cache = PackCache::new(&dir, std::path::Path::new("/models/palm.tflite"), hash, level());
    assert!(cache.read().is_empty(), "no file yet");
    cache.write(&fresh.packs()).unwrap();
    let read = cache.read();
    assert_eq!(read.len(), 2);
    assert!(read.iter().all(|p| p.is_shared()), "panels read in place");
    assert_eq!(read.iter().collect::<Vec<_>>(), fresh.packs());
    let (cached, reused) = Model::with_packs(two_convs(1), read).unwrap();
    assert_eq!(reused, 2);
    assert!(cached.packs().iter().all(|p| p.is_shared()));
    assert_eq!(cached.run(&x).unwrap(), want);

    // Another model's hash reads nothing; so do a truncated file and a foreign magic.
    assert!(PackCache { hash: hash ^ 1, ..cache.clone() }.read().is_empty());
    let bytes = std::fs::read(&cache.path).unwrap();
    std::fs::write(&cache.path, &bytes[..bytes.len() - 4]).unwrap();
    let partial = cache.read();
    assert!(partial.len() < 2, "a truncated matrix is not read");
    let (m, reused) = Model::with_packs(two_convs(1), partial).unwrap();
    assert!(reused < 2);
    assert_eq!(m.run(&x).unwrap(), want);
    let mut foreign = bytes.clone();
    foreign[0] ^= 0xff;
    std::fs::write(&cache.path, &foreign).unwrap();
    assert!(cache.read().is_empty());
    // One flipped bit among the panels fails the file's checksum.
    let mut flipped = bytes.clone();
    let mid = flipped.len() * 2 / 3;
    flipped[mid] ^= 1;
    std::fs::write(&cache.path, &flipped).unwrap();
    assert!(cache.read().is_empty());
    // A table of absurd sizes under a valid checksum (its layout: a 40-byte header whose
    // last 8 bytes are the xxh3-64 of the rest, then n, k and offset per matrix) is passed
    // over, not overflowed.
    let mut absurd = bytes.clone();
    absurd[40..48].copy_from_slice(&u64::MAX.to_le_bytes());
    let sum = xxhash_rust::xxh3::xxh3_64(&absurd[40..]);
    absurd[32..40].copy_from_slice(&sum.to_le_bytes());
    std::fs::write(&cache.path, &absurd).unwrap();
    assert!(cache.read().is_empty());
    std::fs::write(&cache.path, &bytes).unwrap();
    assert_eq!(cache.read().len(), 2, "the file as written reads again");

    // Panels of other weights under this hash: their first and last panels do not hold what
    // packing these weights gives, so they are packed afresh.
    cache.write(&Model::new(two_convs(100)).unwrap().packs()).unwrap();
    let (m, reused) = Model::with_packs(two_convs(1), cache.read()).unwrap();
    assert_eq!(reused, 0);
    assert_eq!(m.run(&x).unwrap(), want);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Equal values, or the first place they differ.
fn same(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    if let Some(i) = (0..got.len()).find(|&i| got[i] != want[i]) {
        panic!("{what}: value {i} is {}, should be {}", got[i], want[i]);
    }
}

/// MAX_POOL, RESIZE_BILINEAR, PAD, FULLY_CONNECTED and CONCATENATION at sizes where the interpreter
/// splits them across threads (a batch of two, so that pieces cross images), against
/// direct loops, on every thread count; pooled buffers come back holding earlier values,
/// so every output value must be written.
#[test]
fn split_operators_match_direct_loops_on_every_thread_count() {
    let (n, h, w, c) = (2, 40, 30, 24);
    let x = rand(n * h * w * c, 21);
    let at = |b: usize, y: usize, xx: usize, k: usize| x[((b * h + y) * w + xx) * c + k];
    // MAX_POOL 3x3, stride 2, SAME (TensorFlow: out = ceil(in / 2), leading pad 0 here
    // because (out - 1) * 2 + 3 - in = 1 is split 0 before, 1 after), then RELU6.
    let (ph, pw) = (h.div_ceil(2), w.div_ceil(2));
    let mut pool_want = vec![0.0f32; n * ph * pw * c];
    for b in 0..n {
        for oy in 0..ph {
            for ox in 0..pw {
                for k in 0..c {
                    let mut m = f32::MIN;
                    for y in 2 * oy..(2 * oy + 3).min(h) {
                        for xx in 2 * ox..(2 * ox + 3).min(w) {
                            m = m.max(at(b, y, xx, k));
                        }
                    }
                    pool_want[((b * ph + oy) * pw + ox) * c + k] = m.clamp(0.0, 6.0);
                }
            }
        }
    }
    // RESIZE_BILINEAR to 2x, half-pixel centres: source p = (o + 0.5) / 2 - 0.5, clamped.
    let (rh, rw) = (2 * h, 2 * w);
    let src = |o: usize, size: usize| -> (usize, usize, f32) {
        let p = ((o as f32 + 0.5) / 2.0 - 0.5).max(0.0);
        let lo = (p.floor() as usize).min(size - 1);
        (lo, (lo + 1).min(size - 1), p - lo as f32)
    };
    let mut resize_want = vec![0.0f32; n * rh * rw * c];
    for b in 0..n {
        for oy in 0..rh {
            let (y0, y1, fy) = src(oy, h);
            for ox in 0..rw {
                let (x0, x1, fx) = src(ox, w);
                for k in 0..c {
                    let top = at(b, y0, x0, k) * (1.0 - fx) + at(b, y0, x1, k) * fx;
                    let bot = at(b, y1, x0, k) * (1.0 - fx) + at(b, y1, x1, k) * fx;
                    resize_want[((b * rh + oy) * rw + ox) * c + k] = top * (1.0 - fy) + bot * fy;
                }
            }
        }
    }
    // PAD rows 1 above and 2 below, columns 3 left, channels 4 in front and 5 after.
    let (qh, qw, qc) = (h + 3, w + 3, c + 9);
    let mut pad_want = vec![0.0f32; n * qh * qw * qc];
    for b in 0..n {
        for y in 0..h {
            for xx in 0..w {
                for k in 0..c {
                    pad_want[((b * qh + y + 1) * qw + xx + 3) * qc + k + 4] = at(b, y, xx, k);
                }
            }
        }
    }
    // FULLY_CONNECTED of every image's values (not a multiple of the 16 lanes) to 7 outputs.
    let in_n = h * w * c;
    let (fw, fb) = (rand(7 * in_n, 22), rand(7, 23));
    let fc_want: Vec<f32> = (0..n * 7).map(|i| fb[i % 7] + (0..in_n).map(|j| x[(i / 7) * in_n + j] as f64 * fw[(i % 7) * in_n + j] as f64).sum::<f64>() as f32).collect();
    let gp = graph(Op::MaxPool { pad: Padding::Same, stride: [2, 2], filter: [3, 3], act: Act::Relu6 }, &[n, h, w, c], vec![], &[n, ph, pw, c]);
    let mut gr = graph(Op::ResizeBilinear { align_corners: false, half_pixel: true }, &[n, h, w, c], vec![t("size", &[2], None)], &[n, rh, rw, c]);
    gr.tensors[1].ints = Some(vec![rh as i32, rw as i32]);
    let mut gd = graph(Op::Pad, &[n, h, w, c], vec![t("p", &[4, 2], None)], &[n, qh, qw, qc]);
    gd.tensors[1].ints = Some(vec![0, 0, 1, 2, 3, 0, 4, 5]);
    let gf = graph(Op::FullyConnected { act: Act::None, keep_dims: false }, &[n, in_n], vec![t("w", &[7, in_n], Some(fw)), t("b", &[7], Some(fb))], &[n, 7]);
    // CONCATENATION of x and a constant along the channels.
    let extra = rand(n * h * w * 5, 24);
    let mut cat_want = Vec::with_capacity(n * h * w * (c + 5));
    for px in 0..n * h * w {
        cat_want.extend_from_slice(&x[px * c..(px + 1) * c]);
        cat_want.extend_from_slice(&extra[px * 5..(px + 1) * 5]);
    }
    let gc = graph(Op::Concat { axis: -1, act: Act::None }, &[n, h, w, c], vec![t("extra", &[n, h, w, 5], Some(extra))], &[n, h, w, c + 5]);
    // A graph whose large intermediate (a 3x resize of x, no zeros in it) goes back to
    // the running thread's buffer pool, for the outputs after it to be cut from.
    let (bh, bw) = (3 * h, 3 * w);
    let mut poison = graph(Op::ResizeBilinear { align_corners: false, half_pixel: true }, &[n, h, w, c], vec![t("size", &[2], None)], &[n, bh, bw, c]);
    poison.tensors[1].ints = Some(vec![bh as i32, bw as i32]);
    poison.tensors.push(t("pooled", &[n, bh / 2, bw / 2, c], None));
    poison.nodes.push(Node { op: Op::MaxPool { pad: Padding::Valid, stride: [2, 2], filter: [2, 2], act: Act::None }, inputs: vec![2], outputs: vec![3] });
    poison.outputs = vec![3];
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            // Each operator's output cut from a pooled buffer of other values.
            let after_poison = |g: &Graph, shape: Vec<usize>| {
                run(&poison, &[Value { data: x.iter().map(|v| v + 2.0).collect(), shape: vec![n, h, w, c] }]).unwrap();
                run(g, &[Value { data: x.clone(), shape }]).unwrap().remove(0).data
            };
            same(&after_poison(&gp, vec![n, h, w, c]), &pool_want, &format!("max pool, {threads} threads"));
            close(&after_poison(&gr, vec![n, h, w, c]), &resize_want, 1e-6);
            same(&after_poison(&gd, vec![n, h, w, c]), &pad_want, &format!("pad, {threads} threads"));
            close(&after_poison(&gf, vec![n, in_n]), &fc_want, 1e-3);
            same(&after_poison(&gc, vec![n, h, w, c]), &cat_want, &format!("concatenation, {threads} threads"));
        });
    }
}

#[test]
fn a_run_from_outside_the_pool_gives_what_a_run_within_it_does() {
    // Model::run hands a run called from a plain thread to one of rayon's workers; its
    // outputs are those of a run within a 1-thread pool, bit for bit, and it returns (a
    // worker waiting on the caller would hang here).
    let (n, h, w, c) = (1, 33, 35, 40);
    let x = rand(n * h * w * c, 31);
    let g = graph(Op::MaxPool { pad: Padding::Same, stride: [2, 2], filter: [3, 3], act: Act::Relu6 }, &[n, h, w, c], vec![], &[n, h.div_ceil(2), w.div_ceil(2), c]);
    let input = || vec![Value { data: x.clone(), shape: vec![n, h, w, c] }];
    let within = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| run(&g, &input()).unwrap());
    let outside = std::thread::scope(|s| s.spawn(|| run(&g, &input()).unwrap()).join().unwrap());
    assert_eq!(outside.len(), within.len());
    same(&outside[0].data, &within[0].data, "max pool, from outside the pool");
}
