//! [`ManoData`]: exactly what a MANO v1.2 model file holds, in `f64`.

use crate::error::{Error, Result};

/// The fingers, in the order the fingertip vertices are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finger {
    /// The thumb.
    Thumb = 0,
    /// The index finger.
    Index = 1,
    /// The middle finger.
    Middle = 2,
    /// The ring finger.
    Ring = 3,
    /// The little finger.
    Little = 4,
}

/// The fingers in fingertip order.
pub const FINGERS: [Finger; 5] = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];

/// The number of joints of the MANO kinematic tree.
pub const NUM_JOINTS: usize = 16;
/// The number of axis-angle pose values of the 15 non-root joints.
pub const NUM_POSE: usize = 45;
/// The number of pose-corrective features: 15 joints x 9 entries of `R - I`.
pub const NUM_POSE_FEATURES: usize = 135;
/// MANO's parents, in MANO's joint order (0 wrist, 1-3 index, 4-6 middle, 7-9 little,
/// 10-12 ring, 13-15 thumb).
pub const MANO_PARENTS: [Option<usize>; NUM_JOINTS] = [None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5), Some(0), Some(7), Some(8), Some(0), Some(10), Some(11), Some(0), Some(13), Some(14)];
/// The fingertip vertices commonly used with the official MANO mesh (778 vertices), in the
/// order thumb, index, middle, ring, little.
pub const OFFICIAL_MANO_TIPS: [u32; 5] = [745, 317, 444, 556, 673];

/// The fingertip vertices FreiHAND's ground truth takes from the MANO mesh (thumb, index,
/// middle, ring, little), for predictions to be scored against its 21 keypoints, which
/// are in our (OpenPose's) order.
pub const FREIHAND_TIPS: [u32; 5] = [744, 320, 443, 554, 671];

/// The fingertip vertices the paper's public release uses (thumb, index, middle, ring,
/// little), kept beside FreiHAND's: the two differ by a vertex or more per finger.
pub const RELEASE_TIPS: [u32; 5] = [745, 333, 444, 555, 672];

/// Which hand a model is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// A right hand (the canonical side).
    Right,
    /// A left hand.
    Left,
}

/// A sparse row-major matrix (compressed rows), used for the joint regressor.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseRows {
    /// Column count.
    pub cols: usize,
    /// Row start offsets into `indices` / `values`, `rows + 1` long.
    pub offsets: Vec<usize>,
    /// Column indices.
    pub indices: Vec<usize>,
    /// Values.
    pub values: Vec<f64>,
}

impl SparseRows {
    /// From a dense row-major matrix, keeping the entries that are not exactly zero.
    pub fn from_dense(rows: usize, cols: usize, dense: &[f64]) -> Self {
        let mut s = SparseRows { cols, offsets: vec![0], indices: vec![], values: vec![] };
        for r in 0..rows {
            for c in 0..cols {
                let v = dense[r * cols + c];
                if v != 0.0 {
                    s.indices.push(c);
                    s.values.push(v);
                }
            }
            s.offsets.push(s.indices.len());
        }
        s
    }
    /// The row count.
    pub fn rows(&self) -> usize {
        self.offsets.len() - 1
    }
    /// The dense row-major matrix.
    pub fn to_dense(&self) -> Vec<f64> {
        let mut d = vec![0.0; self.rows() * self.cols];
        for r in 0..self.rows() {
            for k in self.offsets[r]..self.offsets[r + 1] {
                d[r * self.cols + self.indices[k]] += self.values[k];
            }
        }
        d
    }
    /// The entries `(column, value)` of row `r`.
    pub fn row(&self, r: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        (self.offsets[r]..self.offsets[r + 1]).map(move |k| (self.indices[k], self.values[k]))
    }
}

/// A hand model in MANO form: every array a MANO v1.2 file holds, with MANO's shapes and
/// meanings, plus the five fingertip vertices that make the 21 keypoints.
///
/// Arrays are flat and row-major with the shapes given; `V` is the vertex count.
#[derive(Clone, Debug, PartialEq)]
pub struct ManoData {
    /// `v_template`, `(V, 3)`: the mean-shape mesh at rest, in metres.
    pub v_template: Vec<f64>,
    /// `f`, `(F, 3)`: triangles, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
    /// `shapedirs`, `(V, 3, num_betas)`: the shape blend shapes.
    pub shapedirs: Vec<f64>,
    /// The number of shape components (10 for MANO).
    pub num_betas: usize,
    /// `posedirs`, `(V, 3, 135)`: pose-corrective blend shapes driven by `R_j - I` for the 15
    /// non-root joints, in row-major order of each 3x3 matrix.
    pub posedirs: Vec<f64>,
    /// `J_regressor`, `(16, V)`: joint locations as combinations of shaped vertices.
    pub j_regressor: SparseRows,
    /// `weights`, `(V, 16)`: skinning weights.
    pub weights: Vec<f64>,
    /// The parent of each joint (`kintree_table[0]`), `None` for the root.
    pub parents: [Option<usize>; NUM_JOINTS],
    /// `hands_components`, `(45, 45)`: the pose PCA basis, one component a row.
    pub hands_components: Vec<f64>,
    /// `hands_mean`, `(45,)`: the mean pose in axis-angle.
    pub hands_mean: Vec<f64>,
    /// The fingertip vertices, in the order thumb, index, middle, ring, little.
    pub tips: [u32; 5],
    /// Which hand this is.
    pub side: Side,
}

impl ManoData {
    /// The vertex count `V`.
    pub fn num_vertices(&self) -> usize {
        self.v_template.len() / 3
    }

    /// The template vertex `i`.
    pub fn vertex(&self, i: usize) -> [f64; 3] {
        [self.v_template[3 * i], self.v_template[3 * i + 1], self.v_template[3 * i + 2]]
    }

    /// The fingertip vertex of a finger.
    pub fn tip(&self, finger: Finger) -> usize {
        self.tips[finger as usize] as usize
    }

    /// The rest-pose joints `J_regressor @ v_template`, `(16, 3)`.
    pub fn rest_joints(&self) -> Vec<[f64; 3]> {
        (0..NUM_JOINTS)
            .map(|j| {
                let mut p = [0.0; 3];
                for (c, w) in self.j_regressor.row(j) {
                    for d in 0..3 {
                        p[d] += w * self.v_template[3 * c + d];
                    }
                }
                p
            })
            .collect()
    }

    /// Checks that every array has the shape MANO gives it, that indices are in range,
    /// that the tree is a tree whose parents come first, and that no value is NaN or infinite.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidModel(m));
        if !self.v_template.len().is_multiple_of(3) || self.v_template.is_empty() {
            return bad(format!("v_template has {} values, not (V, 3)", self.v_template.len()));
        }
        let v = self.num_vertices();
        let check = |name: &str, got: usize, want: usize, shape: String| -> Result<()> {
            if got != want { Err(Error::InvalidModel(format!("{name} has {got} values, expected shape {shape} = {want}"))) } else { Ok(()) }
        };
        if self.num_betas == 0 {
            return bad("shapedirs has no shape components".into());
        }
        check("shapedirs", self.shapedirs.len(), v * 3 * self.num_betas, format!("({v}, 3, {})", self.num_betas))?;
        check("posedirs", self.posedirs.len(), v * 3 * NUM_POSE_FEATURES, format!("({v}, 3, 135)"))?;
        check("weights", self.weights.len(), v * NUM_JOINTS, format!("({v}, 16)"))?;
        check("hands_components", self.hands_components.len(), NUM_POSE * NUM_POSE, "(45, 45)".into())?;
        check("hands_mean", self.hands_mean.len(), NUM_POSE, "(45,)".into())?;
        if self.j_regressor.rows() != NUM_JOINTS || self.j_regressor.cols != v {
            return bad(format!("J_regressor has shape ({}, {}), expected (16, {v})", self.j_regressor.rows(), self.j_regressor.cols));
        }
        if self.j_regressor.indices.iter().any(|&c| c >= v) {
            return bad("J_regressor has a column index out of range".into());
        }
        if self.faces.is_empty() {
            return bad("f (faces) is empty".into());
        }
        if let Some(f) = self.faces.iter().find(|f| f.iter().any(|&i| i as usize >= v)) {
            return bad(format!("face {f:?} refers to a vertex beyond {v}"));
        }
        if let Some(&t) = self.tips.iter().find(|&&t| t as usize >= v) {
            return bad(format!("fingertip vertex {t} is beyond the vertex count {v}"));
        }
        if self.parents[0].is_some() {
            return bad("kintree_table: joint 0 must be the root".into());
        }
        for (j, p) in self.parents.iter().enumerate().skip(1) {
            match p {
                Some(p) if *p < j => {}
                _ => return bad(format!("kintree_table: joint {j} has parent {p:?}; parents must precede children")),
            }
        }
        let arrays: [(&str, &[f64]); 6] = [
            ("v_template", &self.v_template),
            ("shapedirs", &self.shapedirs),
            ("posedirs", &self.posedirs),
            ("weights", &self.weights),
            ("hands_components", &self.hands_components),
            ("hands_mean", &self.hands_mean),
        ];
        for (name, a) in arrays {
            if a.iter().any(|x| !x.is_finite()) {
                return bad(format!("{name} holds NaN or infinite values"));
            }
        }
        if self.j_regressor.values.iter().any(|x| !x.is_finite()) {
            return bad("J_regressor holds NaN or infinite values".into());
        }
        Ok(())
    }

    /// The mirror image of this model (a left hand from a right one and back), mirroring the
    /// x axis as MANO's own left and right models do.
    ///
    /// Parameters map as follows: betas are unchanged; each axis-angle vector `(x, y, z)`
    /// (global_orient and every joint) becomes `(x, -y, -z)`; PCA coefficients are unchanged
    /// because the components are mirrored with the pose. With those, the mirrored model
    /// gives the mirror image of the vertices and joints (tested).
    pub fn mirrored(&self) -> ManoData {
        let s = [-1.0, 1.0, 1.0];
        let mut m = self.clone();
        for (i, x) in m.v_template.iter_mut().enumerate() {
            *x *= s[i % 3];
        }
        for f in &mut m.faces {
            f.swap(1, 2);
        }
        let nb = self.num_betas;
        for (i, x) in m.shapedirs.iter_mut().enumerate() {
            *x *= s[(i / nb) % 3];
        }
        for (i, x) in m.posedirs.iter_mut().enumerate() {
            let d = (i / NUM_POSE_FEATURES) % 3;
            let e = (i % NUM_POSE_FEATURES) % 9;
            *x *= s[d] * s[e / 3] * s[e % 3];
        }
        let aa = [1.0, -1.0, -1.0];
        for (i, x) in m.hands_components.iter_mut().enumerate() {
            *x *= aa[(i % NUM_POSE) % 3];
        }
        for (i, x) in m.hands_mean.iter_mut().enumerate() {
            *x *= aa[i % 3];
        }
        m.side = match self.side {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        };
        m
    }
}

/// Mirrors an axis-angle vector (or a run of them) the way [`ManoData::mirrored`] maps pose
/// parameters: `(x, y, z)` becomes `(x, -y, -z)`.
pub fn mirror_axis_angle(values: &mut [f64]) {
    for (i, x) in values.iter_mut().enumerate() {
        if i % 3 != 0 {
            *x = -*x;
        }
    }
}
