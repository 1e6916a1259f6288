//! The animated GLB read back by hand against the glTF 2.0 specification: the container's
//! header and chunks, one morph target per key whose offsets restore that key's vertices, the
//! weights one-hot at each key's time, the accessors' bounds and alignment; and bad
//! animations refused.

use wildhand_model::mesh_io::AnimatedMesh;

/// A tetrahedron moving along x and stretching in z over three keys.
fn moving() -> AnimatedMesh {
    let base = [[0.0, 0.0, 0.5], [0.1, 0.0, 0.5], [0.0, 0.1, 0.5], [0.0, 0.0, 0.6]];
    let keys = (0..3).map(|k| base.iter().map(|v| [v[0] + 0.01 * k as f64, v[1], 0.5 + (v[2] - 0.5) * (1.0 + k as f64)]).collect()).collect();
    AnimatedMesh { faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], keys, times: vec![0.0, 1.0 / 30.0, 2.0 / 30.0], name: "hand 1".into() }
}

struct Glb {
    json: serde_json::Value,
    bin: Vec<u8>,
}

fn parse(b: &[u8]) -> Glb {
    let u32at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u32at(4), 2, "version 2");
    assert_eq!(u32at(8), b.len(), "the header's length is the file's");
    let jl = u32at(12);
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(jl % 4, 0, "chunks are 4-byte aligned");
    let json: serde_json::Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let bl = u32at(20 + jl);
    assert_eq!(&b[24 + jl..28 + jl], b"BIN\0");
    assert_eq!(28 + jl + bl, b.len());
    Glb { json, bin: b[28 + jl..].to_vec() }
}

impl Glb {
    fn floats(&self, acc: usize) -> Vec<f32> {
        let a = &self.json["accessors"][acc];
        let v = &self.json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let off = v["byteOffset"].as_u64().unwrap() as usize + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        assert_eq!(off % 4, 0, "accessor {acc} is aligned");
        let per = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC3" => 3,
            t => panic!("{t}"),
        };
        let n = a["count"].as_u64().unwrap() as usize * per;
        assert!(off + 4 * n <= self.bin.len());
        (0..n).map(|i| f32::from_le_bytes(self.bin[off + 4 * i..off + 4 * i + 4].try_into().unwrap())).collect()
    }
}

#[test]
fn each_key_is_restored_by_its_target_at_its_time() {
    let m = moving();
    let g = parse(&m.to_glb().unwrap());
    let prim = &g.json["meshes"][0]["primitives"][0];
    let base = g.floats(prim["attributes"]["POSITION"].as_u64().unwrap() as usize);
    let targets = prim["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 3);
    assert_eq!(g.json["meshes"][0]["weights"].as_array().unwrap().len(), 3, "default weights, one per target");
    for (k, t) in targets.iter().enumerate() {
        let acc = t["POSITION"].as_u64().unwrap() as usize;
        let d = g.floats(acc);
        // POSITION accessors of targets must have min and max (glTF 2.0, 3.6.2.2).
        let a = &g.json["accessors"][acc];
        let (lo, hi): (Vec<f64>, Vec<f64>) = (serde_json::from_value(a["min"].clone()).unwrap(), serde_json::from_value(a["max"].clone()).unwrap());
        for (i, v) in m.keys[k].iter().enumerate() {
            for c in 0..3 {
                let got = base[3 * i + c] + d[3 * i + c];
                assert!((got as f64 - v[c]).abs() < 1e-6, "key {k} vertex {i}: {got} vs {}", v[c]);
                assert!(d[3 * i + c] as f64 >= lo[c] - 1e-7 && d[3 * i + c] as f64 <= hi[c] + 1e-7);
            }
        }
    }
    // The animation: LINEAR weights over the keys' times, one-hot at each.
    let anim = &g.json["animations"][0];
    assert_eq!(anim["channels"][0]["target"]["path"], "weights");
    let s = &anim["samplers"][0];
    assert_eq!(s["interpolation"], "LINEAR");
    let times = g.floats(s["input"].as_u64().unwrap() as usize);
    assert_eq!(times.len(), 3);
    for (t, want) in times.iter().zip(&m.times) {
        assert!((*t as f64 - want).abs() < 1e-7);
    }
    let ia = &g.json["accessors"][s["input"].as_u64().unwrap() as usize];
    assert!(ia["min"].is_array() && ia["max"].is_array(), "an animation's input needs min and max");
    let w = g.floats(s["output"].as_u64().unwrap() as usize);
    assert_eq!(w.len(), 9);
    for k in 0..3 {
        for j in 0..3 {
            assert_eq!(w[3 * k + j], if j == k { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn bad_animations_are_refused() {
    let mut m = moving();
    m.times[2] = m.times[1];
    assert!(m.to_glb().unwrap_err().to_string().contains("increasing"));
    let mut m = moving();
    m.keys[1].pop();
    assert!(m.to_glb().unwrap_err().to_string().contains("key 1"));
    let mut m = moving();
    m.keys[2][0][0] = f64::NAN;
    assert!(m.to_glb().is_err());
    let m = AnimatedMesh { keys: vec![], times: vec![], ..moving() };
    assert!(m.to_glb().unwrap_err().to_string().contains("at least one key"));
}
