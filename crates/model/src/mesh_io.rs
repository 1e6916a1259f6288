//! Mesh writers: Wavefront OBJ, binary PLY, binary glTF (GLB, with normals) and the JSON of
//! the command-line contract. Every writer writes to a temporary file beside the target and
//! renames it, so a failed write never leaves half a file.

use crate::error::{Error, Result};
use crate::rotation::{add, cross, norm, scale, sub};
use std::path::Path;

/// A triangle mesh with optional 21 keypoints, in metres.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (counter-clockwise seen from outside).
    pub faces: Vec<[u32; 3]>,
    /// The 21 keypoints in OpenPose order, if known.
    pub keypoints: Vec<[f64; 3]>,
}

impl Mesh {
    /// A mesh from flat vertex and keypoint arrays (3 values each) in any float type.
    pub fn from_flat<T: crate::Real>(vertices: &[T], faces: &[[u32; 3]], keypoints: &[T]) -> Self {
        let to3 = |s: &[T]| s.chunks_exact(3).map(|c| [c[0].to64(), c[1].to64(), c[2].to64()]).collect();
        Mesh { vertices: to3(vertices), faces: faces.to_vec(), keypoints: to3(keypoints) }
    }

    /// Checks that faces index existing vertices and coordinates are finite.
    pub fn validate(&self) -> Result<()> {
        let n = self.vertices.len();
        if let Some(f) = self.faces.iter().find(|f| f.iter().any(|&i| i as usize >= n)) {
            return Err(Error::InvalidInput(format!("face {f:?} refers to a vertex beyond {n}")));
        }
        if self.vertices.iter().chain(&self.keypoints).flatten().any(|x| !x.is_finite()) {
            return Err(Error::InvalidInput("mesh coordinates are not all finite".into()));
        }
        Ok(())
    }

    /// Area-weighted unit vertex normals.
    pub fn normals(&self) -> Vec<[f64; 3]> {
        let mut n = vec![[0.0; 3]; self.vertices.len()];
        for f in &self.faces {
            let [a, b, c] = f.map(|v| self.vertices[v as usize]);
            let fnrm = cross(&sub(&b, &a), &sub(&c, &a));
            for &v in f {
                n[v as usize] = add(&n[v as usize], &fnrm);
            }
        }
        n.into_iter()
            .map(|v| {
                let l = norm(&v);
                if l > 0.0 { scale(&v, 1.0 / l) } else { [0.0, 0.0, 1.0] }
            })
            .collect()
    }

    /// The mesh as Wavefront OBJ text.
    pub fn to_obj(&self) -> String {
        let mut s = String::with_capacity(self.vertices.len() * 40 + self.faces.len() * 20);
        s.push_str("# wildhand mesh, metres\n");
        for v in &self.vertices {
            s.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
        }
        for f in &self.faces {
            s.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
        }
        s
    }

    /// The mesh as binary little-endian PLY (float32 positions, uint32 indices).
    pub fn to_ply(&self) -> Vec<u8> {
        let mut b = format!(
            "ply\nformat binary_little_endian 1.0\ncomment wildhand mesh, metres\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            self.vertices.len(),
            self.faces.len()
        )
        .into_bytes();
        for v in &self.vertices {
            for x in v {
                b.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        for f in &self.faces {
            b.push(3);
            for i in f {
                b.extend_from_slice(&i.to_le_bytes());
            }
        }
        b
    }

    /// The mesh as binary glTF 2.0 (GLB): float32 positions and normals, uint32 indices.
    pub fn to_glb(&self) -> Vec<u8> {
        let normals = self.normals();
        let mut bin: Vec<u8> = vec![];
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for v in &self.vertices {
            for k in 0..3 {
                let x = v[k] as f32;
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
        let pos_len = bin.len();
        for n in &normals {
            for x in n {
                bin.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        let idx_off = bin.len();
        for f in &self.faces {
            for i in f {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        let idx_len = bin.len() - idx_off;
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let nv = self.vertices.len();
        if nv == 0 {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let json = serde_json::json!({
            "asset": {"version": "2.0", "generator": "wildhand"},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "name": "hand"}],
            "meshes": [{"name": "hand", "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "mode": 4}]}],
            "buffers": [{"byteLength": bin.len()}],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962},
                {"buffer": 0, "byteOffset": pos_len, "byteLength": pos_len, "target": 34962},
                {"buffer": 0, "byteOffset": idx_off, "byteLength": idx_len, "target": 34963}
            ],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": nv, "type": "VEC3", "min": lo, "max": hi},
                {"bufferView": 1, "componentType": 5126, "count": nv, "type": "VEC3"},
                {"bufferView": 2, "componentType": 5125, "count": 3 * self.faces.len(), "type": "SCALAR"}
            ]
        });
        glb_container(&json, bin)
    }

    /// The contract's JSON: `{"vertices", "joints" (the 21 keypoints), "faces", "units": "m"}`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "vertices": self.vertices,
            "joints": self.keypoints,
            "faces": self.faces,
            "units": "m",
        })
    }

    /// Whether `path` names a format [`Mesh::write`] writes (.obj, .ply, .glb, .json): an
    /// error naming the file otherwise, so a command can refuse it before any work.
    pub fn check_format(path: &Path) -> Result<()> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("obj" | "ply" | "glb" | "json") => Ok(()),
            _ => Err(Error::InvalidInput(format!("{}: unknown mesh format; use .obj, .ply, .glb or .json", path.display()))),
        }
    }

    /// Writes the mesh in the format its extension names: `.obj`, `.ply`, `.glb` or `.json`.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.validate()?;
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let bytes = match ext.as_deref() {
            Some("obj") => self.to_obj().into_bytes(),
            Some("ply") => self.to_ply(),
            Some("glb") => self.to_glb(),
            Some("json") => {
                let mut v = serde_json::to_vec(&self.to_json()).map_err(|e| Error::InvalidInput(e.to_string()))?;
                v.push(b'\n');
                v
            }
            _ => {
                return Err(Error::InvalidInput(format!("{}: unknown mesh format; use .obj, .ply, .glb or .json", path.display())));
            }
        };
        Ok(wildhand_io::write_atomic(path, &bytes)?)
    }
}

/// A binary glTF file: the 12-byte header, the JSON chunk (padded with spaces) and the
/// binary chunk `bin` (which the caller has padded to 4 bytes).
fn glb_container(json: &serde_json::Value, bin: Vec<u8>) -> Vec<u8> {
    let mut js = json.to_string().into_bytes();
    while !js.len().is_multiple_of(4) {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// A mesh that moves: one topology, a vertex position set per key and the key's time.
/// Written as a binary glTF whose mesh has one morph target per key (its offset from the
/// first key's positions and normals) and one animation that blends the targets' weights
/// linearly from key to key, so a viewer plays the exact meshes at the keys. The keys are
/// taken to be in a camera's frame (x right, y down, z forward, as `hands.json`'s camera
/// frame): the node turns them half a turn about x, so viewers show them upright.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnimatedMesh {
    /// Triangles (counter-clockwise seen from outside).
    pub faces: Vec<[u32; 3]>,
    /// The keys' vertex positions (metres), each as many as the first.
    pub keys: Vec<Vec<[f64; 3]>>,
    /// The keys' times (seconds, strictly increasing).
    pub times: Vec<f64>,
    /// The node's and mesh's name.
    pub name: String,
}

impl AnimatedMesh {
    /// Checks the keys: at least one, all of one size and finite, faces in range, times
    /// finite and strictly increasing, one per key.
    pub fn validate(&self) -> Result<()> {
        let n = self.keys.first().map(Vec::len).ok_or_else(|| Error::InvalidInput("an animation needs at least one key".into()))?;
        if self.times.len() != self.keys.len() {
            return Err(Error::InvalidInput(format!("{} keys but {} times", self.keys.len(), self.times.len())));
        }
        if let Some(k) = self.keys.iter().position(|k| k.len() != n) {
            return Err(Error::InvalidInput(format!("key {k} has {} vertices, the first {n}", self.keys[k].len())));
        }
        if self.times.iter().any(|t| !t.is_finite()) || self.times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::InvalidInput("key times must be finite and strictly increasing".into()));
        }
        for k in &self.keys {
            Mesh { vertices: k.clone(), faces: self.faces.clone(), keypoints: vec![] }.validate()?;
        }
        Ok(())
    }

    /// The animation as binary glTF 2.0.
    pub fn to_glb(&self) -> Result<Vec<u8>> {
        self.validate()?;
        let nk = self.keys.len();
        let mesh = |k: usize| Mesh { vertices: self.keys[k].clone(), faces: self.faces.clone(), keypoints: vec![] };
        let base = mesh(0);
        let base_n = base.normals();
        let mut bin: Vec<u8> = vec![];
        let mut views = vec![];
        let mut accessors = vec![];
        // One accessor of float VEC3s over a fresh buffer view; min/max when asked.
        let mut push_vec3 = |bin: &mut Vec<u8>, vals: &[[f64; 3]], bounds: bool, target: Option<u32>| -> usize {
            let off = bin.len();
            let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
            for v in vals {
                for d in 0..3 {
                    let x = v[d] as f32;
                    lo[d] = lo[d].min(x);
                    hi[d] = hi[d].max(x);
                    bin.extend_from_slice(&x.to_le_bytes());
                }
            }
            let mut view = serde_json::json!({"buffer": 0, "byteOffset": off, "byteLength": bin.len() - off});
            if let Some(t) = target {
                view["target"] = t.into();
            }
            views.push(view);
            let mut acc = serde_json::json!({"bufferView": views.len() - 1, "componentType": 5126, "count": vals.len(), "type": "VEC3"});
            if bounds {
                if vals.is_empty() {
                    (lo, hi) = ([0.0; 3], [0.0; 3]);
                }
                acc["min"] = serde_json::json!(lo);
                acc["max"] = serde_json::json!(hi);
            }
            accessors.push(acc);
            accessors.len() - 1
        };
        let pos = push_vec3(&mut bin, &base.vertices, true, Some(34962));
        let nrm = push_vec3(&mut bin, &base_n, false, Some(34962));
        let mut targets = vec![];
        for k in 0..nk {
            let m = mesh(k);
            let dp: Vec<[f64; 3]> = m.vertices.iter().zip(&base.vertices).map(|(a, b)| sub(a, b)).collect();
            let dn: Vec<[f64; 3]> = m.normals().iter().zip(&base_n).map(|(a, b)| sub(a, b)).collect();
            let p = push_vec3(&mut bin, &dp, true, Some(34962));
            let n = push_vec3(&mut bin, &dn, false, Some(34962));
            targets.push(serde_json::json!({"POSITION": p, "NORMAL": n}));
        }
        // Float scalars (the animation's times and weights) over a fresh buffer view.
        let scalar = |bin: &mut Vec<u8>, views: &mut Vec<serde_json::Value>, accessors: &mut Vec<serde_json::Value>, vals: &[f32], bounds: bool| {
            let off = bin.len();
            for v in vals {
                bin.extend_from_slice(&v.to_le_bytes());
            }
            views.push(serde_json::json!({"buffer": 0, "byteOffset": off, "byteLength": bin.len() - off}));
            let mut acc = serde_json::json!({"bufferView": views.len() - 1, "componentType": 5126, "count": vals.len(), "type": "SCALAR"});
            if bounds {
                let lo = vals.iter().copied().fold(f32::MAX, f32::min);
                let hi = vals.iter().copied().fold(f32::MIN, f32::max);
                acc["min"] = serde_json::json!([lo]);
                acc["max"] = serde_json::json!([hi]);
            }
            accessors.push(acc);
            accessors.len() - 1
        };
        let idx_off = bin.len();
        for f in &self.faces {
            for i in f {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        views.push(serde_json::json!({"buffer": 0, "byteOffset": idx_off, "byteLength": bin.len() - idx_off, "target": 34963}));
        accessors.push(serde_json::json!({"bufferView": views.len() - 1, "componentType": 5125, "count": 3 * self.faces.len(), "type": "SCALAR"}));
        let indices = accessors.len() - 1;
        // Times start at 0; the weights at key k are one-hot on target k.
        let t0 = self.times[0];
        let times: Vec<f32> = self.times.iter().map(|t| (t - t0) as f32).collect();
        let input = scalar(&mut bin, &mut views, &mut accessors, &times, true);
        let mut weights = vec![0f32; nk * nk];
        for k in 0..nk {
            weights[k * nk + k] = 1.0;
        }
        let output = scalar(&mut bin, &mut views, &mut accessors, &weights, false);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut initial = vec![0.0f32; nk];
        initial[0] = 1.0;
        let json = serde_json::json!({
            "asset": {"version": "2.0", "generator": "wildhand"},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            // The keys are in a camera's frame (x right, y down, z forward); the node turns
            // them half a turn about x into glTF's (y up, the viewer looking down -z).
            "nodes": [{"mesh": 0, "name": self.name, "rotation": [1.0, 0.0, 0.0, 0.0]}],
            "meshes": [{"name": self.name, "weights": initial, "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": indices, "mode": 4, "targets": targets}]}],
            "animations": [{"name": self.name, "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}], "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
            "buffers": [{"byteLength": bin.len()}],
            "bufferViews": views,
            "accessors": accessors,
        });
        Ok(glb_container(&json, bin))
    }

    /// Writes the animation as `.glb` (atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        let bytes = self.to_glb()?;
        Ok(wildhand_io::write_atomic(path, &bytes)?)
    }
}
