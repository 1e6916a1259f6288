//! Analytic Jacobians of the keypoints and vertices with respect to the shape, the pose
//! (PCA coefficients or axis-angle) and the global orientation.
//!
//! For a point `y` carried by joint `j`, a change of joint `k`'s axis-angle value `p_k^a`
//! (with `k` an ancestor of `j` or `j` itself) moves it by `w × (y - o_k)`, where `o_k` is the
//! posed joint `k` and `w = Rg_parent(k) J_l(p_k) e_a` is the world axis of the change
//! (`J_l` is the left Jacobian of SO(3)). Skinned vertices blend that over their weights and
//! add the pose-corrective term; shape enters through the template, the joints and the chain.

use crate::data::{NUM_JOINTS, NUM_POSE};
use crate::error::{Error, Result};
use crate::keypoints::{OPENPOSE_FROM_MANO, Source};
use crate::model::{HandModel, Params, PoseConfig, PoseSpace, ROOT};
use crate::real::Real;
use crate::rotation::{self, Mat3, Vec3};

/// Values and a Jacobian: `values` holds `rows` numbers (points x 3) and `jacobian` is
/// `rows x cols`, row-major, with columns `[betas | pose | global_orient]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Jacobian<T> {
    /// The point coordinates, 3 per point.
    pub values: Vec<T>,
    /// `rows x cols` partial derivatives.
    pub jacobian: Vec<T>,
    /// `3 x` the number of points.
    pub rows: usize,
    /// `num_betas + pose values + 3`.
    pub cols: usize,
}

impl<T: Copy> Jacobian<T> {
    /// The derivative of value `r` with respect to parameter `c`.
    pub fn at(&self, r: usize, c: usize) -> T {
        self.jacobian[r * self.cols + c]
    }
}

/// The posed state of one hand that the derivatives need.
struct State<T> {
    /// Rest joints J(beta).
    rest: [Vec3<T>; NUM_JOINTS],
    /// World rotation of each joint.
    world: [Mat3<T>; NUM_JOINTS],
    /// Posed joints o_j.
    posed: [Vec3<T>; NUM_JOINTS],
    /// Local rotations R_j.
    local: [Mat3<T>; NUM_JOINTS],
    /// dR_j/dp_j^a.
    drot: [[Mat3<T>; 3]; NUM_JOINTS],
    /// World axes w_ka = Rg_parent(k) J_l(p_k) e_a.
    axes: [[Vec3<T>; 3]; NUM_JOINTS],
    /// d o_j / d beta, `(16, 3, nb)`.
    dposed_dbeta: Vec<T>,
}

impl<T: Real> HandModel<T> {
    fn state(&self, cfg: &PoseConfig, p: &Params<'_, T>) -> State<T> {
        let nb = self.nb;
        let mut full = [T::zero(); 48];
        self.full_pose(cfg, p.pose, p.global_orient, &mut full);
        let z3 = [T::zero(); 3];
        let z9 = [T::zero(); 9];
        let mut st = State {
            rest: [z3; NUM_JOINTS],
            world: [z9; NUM_JOINTS],
            local: [z9; NUM_JOINTS],
            posed: [z3; NUM_JOINTS],
            drot: [[z9; 3]; NUM_JOINTS],
            axes: [[z3; 3]; NUM_JOINTS],
            dposed_dbeta: vec![T::zero(); 48 * nb],
        };
        for j in 0..NUM_JOINTS {
            for d in 0..3 {
                let i = 3 * j + d;
                st.rest[j][d] = (0..nb).fold(self.j_template[i], |a, b| a + self.j_shapedirs[i * nb + b] * p.betas[b]);
            }
        }
        for j in 0..NUM_JOINTS {
            let r = [full[3 * j], full[3 * j + 1], full[3 * j + 2]];
            let (rot, d) = rotation::rodrigues_with_derivatives(&r);
            st.drot[j] = d;
            st.local[j] = rot;
            let jl = rotation::left_jacobian(&r);
            let par = self.parents[j];
            let parent_world = if par == ROOT { rotation::identity() } else { st.world[par] };
            for a in 0..3 {
                st.axes[j][a] = rotation::mat_vec(&parent_world, &[jl[a], jl[3 + a], jl[6 + a]]);
            }
            st.world[j] = rotation::mat_mul(&parent_world, &rot);
            if par == ROOT {
                st.posed[j] = st.rest[j];
                for d in 0..3 {
                    for b in 0..nb {
                        st.dposed_dbeta[(3 * j + d) * nb + b] = self.j_shapedirs[(3 * j + d) * nb + b];
                    }
                }
            } else {
                let rel = rotation::sub(&st.rest[j], &st.rest[par]);
                st.posed[j] = rotation::add(&rotation::mat_vec(&parent_world, &rel), &st.posed[par]);
                for b in 0..nb {
                    let drel: Vec3<T> = std::array::from_fn(|d| self.j_shapedirs[(3 * j + d) * nb + b] - self.j_shapedirs[(3 * par + d) * nb + b]);
                    let m = rotation::mat_vec(&parent_world, &drel);
                    for d in 0..3 {
                        st.dposed_dbeta[(3 * j + d) * nb + b] = st.dposed_dbeta[(3 * par + d) * nb + b] + m[d];
                    }
                }
            }
        }
        st
    }

    /// Writes one point's value and its 3 rows of the full Jacobian (columns: betas, then the
    /// 48 full-pose axis-angle values) for a joint.
    fn joint_rows(&self, st: &State<T>, j: usize, value: &mut [T], rows: &mut [T], nfull: usize) {
        let nb = self.nb;
        value.copy_from_slice(&st.posed[j]);
        for d in 0..3 {
            for b in 0..nb {
                rows[d * nfull + b] = st.dposed_dbeta[(3 * j + d) * nb + b];
            }
        }
        let mut k = self.parents[j];
        while k != ROOT {
            let rel = rotation::sub(&st.posed[j], &st.posed[k]);
            for a in 0..3 {
                let c = rotation::cross(&st.axes[k][a], &rel);
                for d in 0..3 {
                    rows[d * nfull + nb + 3 * k + a] = c[d];
                }
            }
            k = self.parents[k];
        }
    }

    /// The same for a skinned vertex.
    fn vertex_rows(&self, st: &State<T>, p: &Params<'_, T>, i: usize, value: &mut [T], rows: &mut [T], nfull: usize) {
        let nb = self.nb;
        let n3 = 3 * self.nv;
        let vp = self.corrected_vertex(st, p, i);
        // Blend sums over each joint's subtree.
        let mut wsum = [T::zero(); NUM_JOINTS];
        let mut ysum = [[T::zero(); 3]; NUM_JOINTS];
        let mut rbar = [T::zero(); 9];
        let mut v = [T::zero(); 3];
        let mut dbeta = vec![T::zero(); 3 * nb];
        for e in self.w_offsets[i] as usize..self.w_offsets[i + 1] as usize {
            let (j, w) = (self.w_joints[e] as usize, self.w_values[e]);
            let y = rotation::add(&rotation::mat_vec(&st.world[j], &rotation::sub(&vp, &st.rest[j])), &st.posed[j]);
            for q in 0..9 {
                rbar[q] = rbar[q] + w * st.world[j][q];
            }
            for d in 0..3 {
                v[d] = v[d] + w * y[d];
            }
            // Shape: w (Rg_j (S_i - JS_j) + d o_j / d beta).
            for b in 0..nb {
                let ds: Vec3<T> = std::array::from_fn(|d| self.shapedirs[(3 * i + d) * nb + b] - self.j_shapedirs[(3 * j + d) * nb + b]);
                let m = rotation::mat_vec(&st.world[j], &ds);
                for d in 0..3 {
                    dbeta[d * nb + b] = dbeta[d * nb + b] + w * (m[d] + st.dposed_dbeta[(3 * j + d) * nb + b]);
                }
            }
            let mut k = j;
            loop {
                wsum[k] = wsum[k] + w;
                ysum[k] = rotation::add(&ysum[k], &rotation::scale(&y, w));
                k = self.parents[k];
                if k == ROOT {
                    break;
                }
            }
        }
        value.copy_from_slice(&v);
        for d in 0..3 {
            rows[d * nfull..d * nfull + nb].copy_from_slice(&dbeta[d * nb..(d + 1) * nb]);
        }
        for k in 0..NUM_JOINTS {
            let rel = rotation::sub(&ysum[k], &rotation::scale(&st.posed[k], wsum[k]));
            for a in 0..3 {
                let mut c = if wsum[k] == T::zero() { [T::zero(); 3] } else { rotation::cross(&st.axes[k][a], &rel) };
                if k > 0 {
                    // Pose correctives: Rbar * sum_e P[i, :, (k-1)*9 + e] dR_k/dp^a [e].
                    let mut dvp = [T::zero(); 3];
                    for e in 0..9 {
                        if let Some(r) = self.pose_row_of[(k - 1) * 9 + e] {
                            let de = st.drot[k][a][e];
                            for d in 0..3 {
                                dvp[d] = dvp[d] + self.posedirs_t[r * n3 + 3 * i + d] * de;
                            }
                        }
                    }
                    c = rotation::add(&c, &rotation::mat_vec(&rbar, &dvp));
                }
                for d in 0..3 {
                    rows[d * nfull + nb + 3 * k + a] = c[d];
                }
            }
        }
    }

    /// Vertex `i` shaped and pose-corrected, before skinning: `T + S beta + P f`.
    fn corrected_vertex(&self, st: &State<T>, p: &Params<'_, T>, i: usize) -> Vec3<T> {
        let nb = self.nb;
        let n3 = 3 * self.nv;
        let mut vp: Vec3<T> = std::array::from_fn(|d| self.template[3 * i + d]);
        for b in 0..nb {
            for d in 0..3 {
                vp[d] = vp[d] + self.shapedirs[(3 * i + d) * nb + b] * p.betas[b];
            }
        }
        for (r, &f) in self.pose_rows.iter().enumerate() {
            let (j, e) = (1 + f / 9, f % 9);
            let eye = if e % 4 == 0 { T::one() } else { T::zero() };
            let feat = st.local[j][e] - eye;
            for d in 0..3 {
                vp[d] = vp[d] + self.posedirs_t[r * n3 + 3 * i + d] * feat;
            }
        }
        vp
    }

    /// The skinned position of vertex `i` given the posed state.
    fn vertex_value(&self, st: &State<T>, p: &Params<'_, T>, i: usize) -> [T; 3] {
        let vp = self.corrected_vertex(st, p, i);
        let mut v = [T::zero(); 3];
        for e in self.w_offsets[i] as usize..self.w_offsets[i + 1] as usize {
            let (j, w) = (self.w_joints[e] as usize, self.w_values[e]);
            let y = rotation::add(&rotation::mat_vec(&st.world[j], &rotation::sub(&vp, &st.rest[j])), &st.posed[j]);
            for d in 0..3 {
                v[d] = v[d] + w * y[d];
            }
        }
        v
    }

    /// The 21 keypoints (OpenPose order, 63 values) of one hand, without the rest of the
    /// mesh: the 16 joints and the five fingertip vertices alone. Equal to the forward
    /// function's keypoints, at a fraction of its cost.
    pub fn keypoints(&self, cfg: &PoseConfig, params: &Params<'_, T>) -> Result<Vec<T>> {
        let b = self.check_params(cfg, params)?;
        if b != 1 {
            return Err(Error::InvalidInput(format!("keypoints() is for one hand; got {b}")));
        }
        let st = self.state(cfg, params);
        let mut out = vec![T::zero(); 63];
        for (k, src) in OPENPOSE_FROM_MANO.iter().enumerate() {
            let p = match *src {
                Source::Joint(j) => st.posed[j],
                Source::Tip(f) => self.vertex_value(&st, params, self.tips[f as usize] as usize),
            };
            out[3 * k..3 * k + 3].copy_from_slice(&p);
        }
        Ok(out)
    }

    /// The Jacobian of the 21 keypoints (OpenPose order) of one hand.
    pub fn keypoint_jacobian(&self, cfg: &PoseConfig, params: &Params<'_, T>) -> Result<Jacobian<T>> {
        let points: Vec<Point> = OPENPOSE_FROM_MANO
            .iter()
            .map(|s| match *s {
                Source::Joint(j) => Point::Joint(j),
                Source::Tip(f) => Point::Vertex(self.tips[f as usize] as usize),
            })
            .collect();
        self.point_jacobian(cfg, params, &points)
    }

    /// The Jacobian of all vertices of one hand.
    pub fn vertex_jacobian(&self, cfg: &PoseConfig, params: &Params<'_, T>) -> Result<Jacobian<T>> {
        let points: Vec<Point> = (0..self.nv).map(Point::Vertex).collect();
        self.point_jacobian(cfg, params, &points)
    }

    /// The Jacobian of the 16 posed joints (MANO order) of one hand.
    pub fn joint_jacobian(&self, cfg: &PoseConfig, params: &Params<'_, T>) -> Result<Jacobian<T>> {
        let points: Vec<Point> = (0..NUM_JOINTS).map(Point::Joint).collect();
        self.point_jacobian(cfg, params, &points)
    }

    fn point_jacobian(&self, cfg: &PoseConfig, params: &Params<'_, T>, points: &[Point]) -> Result<Jacobian<T>> {
        let b = self.check_params(cfg, params)?;
        if b != 1 {
            return Err(Error::InvalidInput(format!("a Jacobian is for one hand; got {b}")));
        }
        let nb = self.nb;
        let np = cfg.space.len();
        let nfull = nb + 48;
        let cols = nb + np + 3;
        let st = self.state(cfg, params);
        let rows = 3 * points.len();
        let mut values = vec![T::zero(); rows];
        let mut full = vec![T::zero(); 3 * nfull];
        let mut jac = vec![T::zero(); rows * cols];
        for (q, src) in points.iter().enumerate() {
            full.fill(T::zero());
            let val = &mut values[3 * q..3 * q + 3];
            match *src {
                Point::Joint(j) => self.joint_rows(&st, j, val, &mut full, nfull),
                Point::Vertex(i) => self.vertex_rows(&st, params, i, val, &mut full, nfull),
            }
            for d in 0..3 {
                let src_row = &full[d * nfull..(d + 1) * nfull];
                let dst = &mut jac[(3 * q + d) * cols..(3 * q + d + 1) * cols];
                dst[..nb].copy_from_slice(&src_row[..nb]);
                // Finger pose: axis-angle columns of joints 1..15, or their PCA combination.
                let hand = &src_row[nb + 3..nb + 48];
                match cfg.space {
                    PoseSpace::AxisAngle => dst[nb..nb + NUM_POSE].copy_from_slice(hand),
                    PoseSpace::Pca(n) => {
                        // dst[m] = sum_h components[m][h] hand[h], summed in h's order as a
                        // dot product would; a joint's row is non-zero at its ancestors' 3
                        // values each only, so the zeros are skipped.
                        let out = &mut dst[nb..nb + n];
                        out.fill(T::zero());
                        for (h, &v) in hand.iter().enumerate() {
                            if v != T::zero() {
                                for (o, &c) in out.iter_mut().zip(&self.components_t[h * NUM_POSE..h * NUM_POSE + n]) {
                                    *o = *o + c * v;
                                }
                            }
                        }
                    }
                }
                dst[nb + np..].copy_from_slice(&src_row[nb..nb + 3]);
            }
        }
        Ok(Jacobian { values, jacobian: jac, rows, cols })
    }
}

/// A point whose Jacobian is wanted.
#[derive(Clone, Copy)]
enum Point {
    Joint(usize),
    Vertex(usize),
}
