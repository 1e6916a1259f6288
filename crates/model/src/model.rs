//! [`HandModel`]: a [`ManoData`] prepared for computing in `f32` or `f64`, with the batched
//! forward function M(beta, theta).

use crate::data::{ManoData, NUM_JOINTS, NUM_POSE, NUM_POSE_FEATURES};
use crate::error::{Error, Result};
use crate::keypoints::{NUM_KEYPOINTS, gather};
use crate::real::Real;
use crate::rotation::{self, Mat3};
use rayon::prelude::*;

/// How the finger pose is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseSpace {
    /// This many PCA coefficients (1 to 45) on MANO's `hands_components`.
    Pca(usize),
    /// 45 axis-angle values, three for each of the 15 non-root joints in MANO order.
    AxisAngle,
}

impl PoseSpace {
    /// The number of pose values per hand.
    pub fn len(&self) -> usize {
        match *self {
            PoseSpace::Pca(n) => n,
            PoseSpace::AxisAngle => NUM_POSE,
        }
    }
    /// Whether there are no pose values (never, for a valid space).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// How pose values are turned into joint rotations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoseConfig {
    /// PCA coefficients or axis-angle.
    pub space: PoseSpace,
    /// When false (MANO's default), `hands_mean` is added to the finger pose; when true the
    /// zero pose is the flat hand.
    pub flat_hand_mean: bool,
}

impl Default for PoseConfig {
    /// Ten PCA components, with the mean pose added: the paper's setting.
    fn default() -> Self {
        PoseConfig { space: PoseSpace::Pca(10), flat_hand_mean: false }
    }
}

impl PoseConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<()> {
        if let PoseSpace::Pca(n) = self.space
            && (n == 0 || n > NUM_POSE)
        {
            return Err(Error::InvalidInput(format!("PCA component count {n} is outside 1..=45")));
        }
        Ok(())
    }
}

/// The parameters of a batch of hands, as flat slices: `betas` holds `B * num_betas` values,
/// `pose` holds `B * config.space.len()`, `global_orient` holds `B * 3` (MANO's root
/// rotation, axis-angle, about the rest-pose wrist joint).
#[derive(Clone, Copy, Debug)]
pub struct Params<'a, T> {
    /// Shape coefficients.
    pub betas: &'a [T],
    /// Pose values (PCA coefficients or axis-angle).
    pub pose: &'a [T],
    /// Root rotations.
    pub global_orient: &'a [T],
}

/// The result of the forward function for a batch of `B` hands, as flat row-major arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output<T> {
    /// The batch size `B`.
    pub batch: usize,
    /// `(B, V, 3)` posed vertices.
    pub vertices: Vec<T>,
    /// `(B, 16, 3)` posed joints in MANO order.
    pub joints: Vec<T>,
    /// `(B, 21, 3)` keypoints in OpenPose order (16 joints plus 5 fingertip vertices).
    pub keypoints: Vec<T>,
}

impl<T: Copy> Output<T> {
    /// The vertices of hand `h`, `3 V` values.
    pub fn hand_vertices(&self, h: usize) -> &[T] {
        let n = self.vertices.len() / self.batch.max(1);
        &self.vertices[h * n..(h + 1) * n]
    }
    /// The 16 joints of hand `h`, 48 values.
    pub fn hand_joints(&self, h: usize) -> &[T] {
        &self.joints[h * 48..(h + 1) * 48]
    }
    /// The 21 keypoints of hand `h`, 63 values.
    pub fn hand_keypoints(&self, h: usize) -> &[T] {
        &self.keypoints[h * 63..(h + 1) * 63]
    }
}

/// A hand model ready to evaluate in `T` (`f32` or `f64`).
#[derive(Clone, Debug)]
pub struct HandModel<T: Real> {
    pub(crate) data: ManoData,
    pub(crate) nv: usize,
    pub(crate) nb: usize,
    /// `3 V` template values.
    pub(crate) template: Vec<T>,
    /// `(num_betas, 3 V)`: shapedirs transposed for the batched product.
    pub(crate) shapedirs_t: Vec<T>,
    /// `(V, 3, num_betas)` as in the file, for Jacobians.
    pub(crate) shapedirs: Vec<T>,
    /// The pose-feature indices whose posedirs are not all zero.
    pub(crate) pose_rows: Vec<usize>,
    /// For each of the 135 features, its row in `posedirs_t`, if any.
    pub(crate) pose_row_of: [Option<usize>; NUM_POSE_FEATURES],
    /// `(pose_rows.len(), 3 V)`: the non-zero posedirs rows, transposed.
    pub(crate) posedirs_t: Vec<T>,
    /// `J_regressor @ v_template`, 48 values.
    pub(crate) j_template: [T; 48],
    /// `J_regressor @ shapedirs`, `(48, num_betas)`.
    pub(crate) j_shapedirs: Vec<T>,
    /// Skinning weights in compressed rows: vertex `i` has entries `w_offsets[i]..w_offsets[i+1]`.
    pub(crate) w_offsets: Vec<u32>,
    pub(crate) w_joints: Vec<u8>,
    pub(crate) w_values: Vec<T>,
    pub(crate) parents: [usize; NUM_JOINTS],
    /// `(45, 45)` PCA components, one a row.
    pub(crate) components: Vec<T>,
    /// The same transposed, one axis-angle value a row: the Jacobian's PCA columns are
    /// sums over a row's non-zero axis-angle derivatives alone.
    pub(crate) components_t: Vec<T>,
    pub(crate) mean: [T; NUM_POSE],
    pub(crate) tips: [u32; 5],
}

/// A parent index that marks the root.
pub(crate) const ROOT: usize = usize::MAX;

/// The hands one worker evaluates at a time.
const CHUNK: usize = 16;

/// Per-worker scratch space, allocated once per chunk of hands.
struct Workspace<T> {
    pose: Vec<T>,
    rots: Vec<T>,
    feats: Vec<T>,
    vposed: Vec<T>,
    rest: Vec<T>,
    skin: Vec<T>,
}

impl<T: Real> HandModel<T> {
    /// Prepares model data for evaluation. Fails if the data are inconsistent.
    pub fn new(data: ManoData) -> Result<Self> {
        data.validate()?;
        let nv = data.num_vertices();
        let nb = data.num_betas;
        let n3 = 3 * nv;
        let template = data.v_template.iter().map(|&x| T::of(x)).collect();
        let mut shapedirs_t = vec![T::zero(); nb * n3];
        for i in 0..n3 {
            for b in 0..nb {
                shapedirs_t[b * n3 + i] = T::of(data.shapedirs[i * nb + b]);
            }
        }
        let shapedirs = data.shapedirs.iter().map(|&x| T::of(x)).collect();
        // One pass in the file's order finds the features with any non-zero value.
        let mut used = [false; NUM_POSE_FEATURES];
        for row in data.posedirs.chunks_exact(NUM_POSE_FEATURES) {
            for (u, &v) in used.iter_mut().zip(row) {
                *u |= v != 0.0;
            }
        }
        let pose_rows: Vec<usize> = (0..NUM_POSE_FEATURES).filter(|&f| used[f]).collect();
        let mut pose_row_of = [None; NUM_POSE_FEATURES];
        let mut posedirs_t = vec![T::zero(); pose_rows.len() * n3];
        for (r, &f) in pose_rows.iter().enumerate() {
            pose_row_of[f] = Some(r);
        }
        for (i, row) in data.posedirs.chunks_exact(NUM_POSE_FEATURES).enumerate() {
            for (r, &f) in pose_rows.iter().enumerate() {
                posedirs_t[r * n3 + i] = T::of(row[f]);
            }
        }
        let mut j_template = [T::zero(); 48];
        let mut j_shapedirs = vec![T::zero(); 48 * nb];
        for j in 0..NUM_JOINTS {
            for (c, w) in data.j_regressor.row(j) {
                for d in 0..3 {
                    let acc = j_template[3 * j + d].to64() + w * data.v_template[3 * c + d];
                    j_template[3 * j + d] = T::of(acc);
                    for b in 0..nb {
                        let s = &mut j_shapedirs[(3 * j + d) * nb + b];
                        *s = T::of(s.to64() + w * data.shapedirs[(3 * c + d) * nb + b]);
                    }
                }
            }
        }
        let mut w_offsets = vec![0u32];
        let mut w_joints = vec![];
        let mut w_values = vec![];
        for i in 0..nv {
            for j in 0..NUM_JOINTS {
                let w = data.weights[i * NUM_JOINTS + j];
                if w != 0.0 {
                    w_joints.push(j as u8);
                    w_values.push(T::of(w));
                }
            }
            w_offsets.push(w_joints.len() as u32);
        }
        let mut parents = [ROOT; NUM_JOINTS];
        for (j, p) in data.parents.iter().enumerate() {
            if let Some(p) = p {
                parents[j] = *p;
            }
        }
        let components: Vec<T> = data.hands_components.iter().map(|&x| T::of(x)).collect();
        let components_t = (0..NUM_POSE * NUM_POSE).map(|k| components[(k % NUM_POSE) * NUM_POSE + k / NUM_POSE]).collect();
        let mut mean = [T::zero(); NUM_POSE];
        for (m, &x) in mean.iter_mut().zip(&data.hands_mean) {
            *m = T::of(x);
        }
        let tips = data.tips;
        Ok(HandModel {
            data,
            nv,
            nb,
            template,
            shapedirs_t,
            shapedirs,
            pose_rows,
            pose_row_of,
            posedirs_t,
            j_template,
            j_shapedirs,
            w_offsets,
            w_joints,
            w_values,
            parents,
            components,
            components_t,
            mean,
            tips,
        })
    }

    /// The model data this was prepared from.
    pub fn data(&self) -> &ManoData {
        &self.data
    }
    /// The vertex count.
    pub fn num_vertices(&self) -> usize {
        self.nv
    }
    /// The number of shape coefficients.
    pub fn num_betas(&self) -> usize {
        self.nb
    }
    /// The faces.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.data.faces
    }
    /// The parent of each joint, `None` for the root.
    pub fn parent(&self, j: usize) -> Option<usize> {
        (self.parents[j] != ROOT).then_some(self.parents[j])
    }

    /// Checks a batch's slices against the configuration and returns the batch size.
    pub fn check_params(&self, cfg: &PoseConfig, p: &Params<'_, T>) -> Result<usize> {
        cfg.validate()?;
        let np = cfg.space.len();
        if !p.global_orient.len().is_multiple_of(3) {
            return Err(Error::InvalidInput(format!("global_orient has {} values, not a multiple of 3", p.global_orient.len())));
        }
        let b = p.global_orient.len() / 3;
        if p.betas.len() != b * self.nb {
            return Err(Error::InvalidInput(format!("betas has {} values; {b} hands of this model need {} ({} each)", p.betas.len(), b * self.nb, self.nb)));
        }
        if p.pose.len() != b * np {
            return Err(Error::InvalidInput(format!("pose has {} values; {b} hands need {} ({np} each for {:?})", p.pose.len(), b * np, cfg.space)));
        }
        for (name, s) in [("betas", p.betas), ("pose", p.pose), ("global_orient", p.global_orient)] {
            if let Some(i) = s.iter().position(|x| !x.is_finite()) {
                return Err(Error::InvalidInput(format!("{name}[{i}] is not finite")));
            }
        }
        Ok(b)
    }

    /// The 48 full-pose axis-angle values (root first, MANO joint order) of one hand.
    pub(crate) fn full_pose(&self, cfg: &PoseConfig, pose: &[T], orient: &[T], out: &mut [T]) {
        out[..3].copy_from_slice(&orient[..3]);
        let hand = &mut out[3..48];
        if cfg.flat_hand_mean {
            hand.fill(T::zero());
        } else {
            hand.copy_from_slice(&self.mean);
        }
        match cfg.space {
            PoseSpace::AxisAngle => {
                for (h, &p) in hand.iter_mut().zip(pose) {
                    *h = *h + p;
                }
            }
            PoseSpace::Pca(n) => {
                for (m, &c) in pose[..n].iter().enumerate() {
                    let comp = &self.components[m * NUM_POSE..(m + 1) * NUM_POSE];
                    for (h, &v) in hand.iter_mut().zip(comp) {
                        *h = *h + c * v;
                    }
                }
            }
        }
    }

    /// Evaluates M(beta, theta) for a batch of hands.
    pub fn forward(&self, cfg: &PoseConfig, params: &Params<'_, T>) -> Result<Output<T>> {
        let mut out = Output::default();
        self.forward_into(cfg, params, &mut out)?;
        Ok(out)
    }

    /// Evaluates M(beta, theta) for a batch of hands into `out`, reusing its buffers.
    /// Batches of more than 16 hands run in parallel on rayon's pool.
    pub fn forward_into(&self, cfg: &PoseConfig, params: &Params<'_, T>, out: &mut Output<T>) -> Result<()> {
        let b = self.check_params(cfg, params)?;
        let n3 = 3 * self.nv;
        out.batch = b;
        out.vertices.resize(b * n3, T::zero());
        out.joints.resize(b * 48, T::zero());
        out.keypoints.resize(b * 63, T::zero());
        let np = cfg.space.len();
        let nb = self.nb;
        let run = |ws: &mut Workspace<T>, c: usize, v: &mut [T], j: &mut [T], k: &mut [T]| {
            let h0 = c * CHUNK;
            let n = j.len() / 48;
            self.run_chunk(cfg, &params.betas[h0 * nb..(h0 + n) * nb], &params.pose[h0 * np..(h0 + n) * np], &params.global_orient[h0 * 3..(h0 + n) * 3], ws, v, j, k);
        };
        if b <= CHUNK {
            let mut ws = self.workspace(b);
            run(&mut ws, 0, &mut out.vertices, &mut out.joints, &mut out.keypoints);
        } else {
            out.vertices
                .par_chunks_mut(CHUNK * n3)
                .zip(out.joints.par_chunks_mut(CHUNK * 48))
                .zip(out.keypoints.par_chunks_mut(CHUNK * 63))
                .enumerate()
                .for_each_init(|| self.workspace(CHUNK), |ws, (c, ((v, j), k))| run(ws, c, v, j, k));
        }
        Ok(())
    }

    fn workspace(&self, n: usize) -> Workspace<T> {
        let z = T::zero();
        Workspace {
            pose: vec![z; n * 48],
            rots: vec![z; n * NUM_JOINTS * 9],
            feats: vec![z; n * self.pose_rows.len()],
            vposed: vec![z; n * 3 * self.nv],
            rest: vec![z; n * 48],
            skin: vec![z; n * NUM_JOINTS * 12],
        }
    }

    /// The forward function for `n <= CHUNK` hands, with no allocation.
    #[allow(clippy::too_many_arguments)]
    fn run_chunk(&self, cfg: &PoseConfig, betas: &[T], pose: &[T], orient: &[T], ws: &mut Workspace<T>, verts: &mut [T], joints: &mut [T], kps: &mut [T]) {
        let n = orient.len() / 3;
        let n3 = 3 * self.nv;
        let np = cfg.space.len();
        let nb = self.nb;
        let k = self.pose_rows.len();
        let one = T::one();
        // Rotations and pose features.
        for h in 0..n {
            let full = &mut ws.pose[h * 48..(h + 1) * 48];
            self.full_pose(cfg, &pose[h * np..(h + 1) * np], &orient[h * 3..h * 3 + 3], full);
            for j in 0..NUM_JOINTS {
                let r = rotation::rodrigues(&[full[3 * j], full[3 * j + 1], full[3 * j + 2]]);
                ws.rots[(h * NUM_JOINTS + j) * 9..(h * NUM_JOINTS + j + 1) * 9].copy_from_slice(&r);
            }
            for (r, &f) in self.pose_rows.iter().enumerate() {
                let (j, e) = (1 + f / 9, f % 9);
                let eye = if e % 4 == 0 { one } else { T::zero() };
                ws.feats[h * k + r] = ws.rots[(h * NUM_JOINTS + j) * 9 + e] - eye;
            }
        }
        // Shaped and pose-corrected vertices: T + S beta + P f, as two matrix products.
        let vposed = &mut ws.vposed[..n * n3];
        for h in 0..n {
            vposed[h * n3..(h + 1) * n3].copy_from_slice(&self.template);
        }
        T::gemm(n, nb, n3, betas, &self.shapedirs_t, one, vposed);
        if k > 0 {
            T::gemm(n, k, n3, &ws.feats[..n * k], &self.posedirs_t, one, vposed);
        }
        for h in 0..n {
            // Rest joints J = J_regressor (T + S beta).
            let rest = &mut ws.rest[h * 48..(h + 1) * 48];
            let hb = &betas[h * nb..(h + 1) * nb];
            for (i, r) in rest.iter_mut().enumerate() {
                let row = &self.j_shapedirs[i * nb..(i + 1) * nb];
                *r = row.iter().zip(hb).fold(self.j_template[i], |acc, (&s, &b)| acc + s * b);
            }
            // The kinematic chain: world rotations and posed joints, then skinning matrices
            // A_j = [Rg_j | o_j - Rg_j J_j].
            let rots = &ws.rots[h * NUM_JOINTS * 9..(h + 1) * NUM_JOINTS * 9];
            let hj = &mut joints[h * 48..(h + 1) * 48];
            let skin = &mut ws.skin[h * NUM_JOINTS * 12..(h + 1) * NUM_JOINTS * 12];
            let mut world: [Mat3<T>; NUM_JOINTS] = [[T::zero(); 9]; NUM_JOINTS];
            for j in 0..NUM_JOINTS {
                let rj: Mat3<T> = rots[j * 9..j * 9 + 9].try_into().unwrap_or([T::zero(); 9]);
                let jr = [rest[3 * j], rest[3 * j + 1], rest[3 * j + 2]];
                let o = match self.parents[j] {
                    ROOT => {
                        world[j] = rj;
                        jr
                    }
                    p => {
                        world[j] = rotation::mat_mul(&world[p], &rj);
                        let rel = [jr[0] - rest[3 * p], jr[1] - rest[3 * p + 1], jr[2] - rest[3 * p + 2]];
                        let moved = rotation::mat_vec(&world[p], &rel);
                        [moved[0] + hj[3 * p], moved[1] + hj[3 * p + 1], moved[2] + hj[3 * p + 2]]
                    }
                };
                hj[3 * j..3 * j + 3].copy_from_slice(&o);
                let rw = &world[j];
                let t = rotation::mat_vec(rw, &jr);
                let s = &mut skin[j * 12..j * 12 + 12];
                for r in 0..3 {
                    s[r * 4] = rw[r * 3];
                    s[r * 4 + 1] = rw[r * 3 + 1];
                    s[r * 4 + 2] = rw[r * 3 + 2];
                    s[r * 4 + 3] = o[r] - t[r];
                }
            }
            // Linear blend skinning.
            let hv = &mut verts[h * n3..(h + 1) * n3];
            let vp = &vposed[h * n3..(h + 1) * n3];
            for i in 0..self.nv {
                let mut m = [T::zero(); 12];
                for e in self.w_offsets[i] as usize..self.w_offsets[i + 1] as usize {
                    let w = self.w_values[e];
                    let a = &skin[self.w_joints[e] as usize * 12..self.w_joints[e] as usize * 12 + 12];
                    for q in 0..12 {
                        m[q] = m[q] + w * a[q];
                    }
                }
                let (x, y, z) = (vp[3 * i], vp[3 * i + 1], vp[3 * i + 2]);
                for r in 0..3 {
                    hv[3 * i + r] = m[r * 4] * x + m[r * 4 + 1] * y + m[r * 4 + 2] * z + m[r * 4 + 3];
                }
            }
            gather(hj, hv, &self.tips, &mut kps[h * 63..(h + 1) * 63]);
        }
    }

    /// The number of keypoints (21).
    pub fn num_keypoints(&self) -> usize {
        NUM_KEYPOINTS
    }
}
