//! The paper's losses: L = w2d L2D + w3d L3D + wmask Lmask + wreg Lreg (1, 100, 100, 10).
//!
//! - L2D: L1 distance of the projected keypoints to the 2D labels, averaged over visible
//!   coordinates;
//! - L3D: squared L2 distance of `R J` to the 3D labels, averaged over keypoints and over
//!   the samples that have 3D labels;
//! - Lmask: `1 - mean H(projected vertex)`, with the soft mask H sampled bilinearly,
//!   averaged over the samples that have masks;
//! - Lreg: `|theta|^2 + 1e4 |beta|^2`, averaged over the batch;
//! - Llimits (off in the paper; `wlimits`): the squared excess (degrees) of each finger
//!   joint's decoded flexion, abduction and twist beyond its anatomical range
//!   ([`wildhand_model::anatomy`]), summed over joints and averaged over the batch;
//! - Lparams (pre-training on synthetic data): squared distance of v to the true v, the
//!   rotation compared as matrices (no wrap-around at pi), t in tenths of the crop side, s in
//!   tenths of the typical scale, beta in units of 0.03 (the synthetic range), theta as is.

use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor, TensorData};
use wildhand_model::anatomy::{Anatomy, LIMITS};
use wildhand_model::{HandModel, ManoData, PoseConfig};

/// The loss weights (the paper's by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossWeights {
    /// L2D.
    pub w2d: f32,
    /// L3D.
    pub w3d: f32,
    /// Lmask.
    pub wmask: f32,
    /// Lreg.
    pub wreg: f32,
    /// The shape weight inside Lreg.
    pub beta: f32,
    /// Llimits (0, the paper's, by default).
    pub wlimits: f32,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights { w2d: 1.0, w3d: 100.0, wmask: 100.0, wreg: 10.0, beta: 1e4, wlimits: 0.0 }
    }
}

/// L1 on projected keypoints `[B, K, 2]` against labels, over visible ones (`vis [B, K]`, 0/1).
pub fn l2d(pred: Tensor<3>, gt: Tensor<3>, vis: Tensor<2>) -> Tensor<1> {
    let [b, k, _] = pred.dims();
    let v = vis.reshape([b, k, 1]);
    let n = v.clone().sum().mul_scalar(2.0).clamp_min(1.0);
    ((pred - gt).abs() * v).sum() / n
}

/// Squared L2 on 3D keypoints `[B, K, 3]`, averaged over keypoints and over samples with
/// labels (`has [B]`, 0/1).
pub fn l3d(pred: Tensor<3>, gt: Tensor<3>, has: Tensor<1>) -> Tensor<1> {
    let [b, _, _] = pred.dims();
    let per = (pred - gt).powf_scalar(2.0).sum_dim(2).mean_dim(1).reshape([b]);
    (per * has.clone()).sum() / has.sum().clamp_min(1.0)
}

/// `|theta|^2 + beta_weight |beta|^2`, averaged over the batch.
pub fn lreg(pose: Tensor<2>, betas: Tensor<2>, beta_weight: f32) -> Tensor<1> {
    (pose.powf_scalar(2.0).sum_dim(1) + betas.powf_scalar(2.0).sum_dim(1).mul_scalar(beta_weight)).mean()
}

/// Bilinear samples `[B, N]` of fields `[B, H, W]` at pixel positions `[B, N, 2]` (u, v;
/// pixel centres at whole numbers, clamped at the border); differentiable in the positions.
pub fn sample_bilinear(field: Tensor<3>, pts: Tensor<3>) -> Tensor<2> {
    let [b, h, w] = field.dims();
    let n = pts.dims()[1];
    let flat = field.reshape([b, h * w]);
    let x = pts.clone().narrow(2, 0, 1).reshape([b, n]).clamp(0.0, (w - 1) as f32);
    let y = pts.narrow(2, 1, 1).reshape([b, n]).clamp(0.0, (h - 1) as f32);
    let x0 = x.clone().floor().detach().clamp(0.0, (w.max(2) - 2) as f32);
    let y0 = y.clone().floor().detach().clamp(0.0, (h.max(2) - 2) as f32);
    let (fx, fy) = (x - x0.clone(), y - y0.clone());
    let idx = |dx: f32, dy: f32| -> Tensor<2, Int> { ((y0.clone() + dy) * w as f32 + x0.clone() + dx).int() };
    let g = |i: Tensor<2, Int>| flat.clone().gather(1, i);
    let (a, bb, c, d) = (g(idx(0.0, 0.0)), g(idx(1.0, 0.0)), g(idx(0.0, 1.0)), g(idx(1.0, 1.0)));
    let one_x = fx.clone().neg().add_scalar(1.0);
    let one_y = fy.clone().neg().add_scalar(1.0);
    (a * one_x.clone() + bb * fx.clone()) * one_y + (c * one_x + d * fx) * fy
}

/// `1 - mean H(projected vertex)` over samples with masks (`has [B]`, 0/1).
pub fn lmask(field: Tensor<3>, projected: Tensor<3>, has: Tensor<1>) -> Tensor<1> {
    let b = field.dims()[0];
    let per = sample_bilinear(field, projected).mean_dim(1).reshape([b]).neg().add_scalar(1.0);
    (per * has.clone()).sum() / has.sum().clamp_min(1.0)
}

/// The pre-training loss on v against the true v `[B, 16 + P]` (rot as axis-angle, t, s,
/// beta, theta), over samples that have it (`has [B]`, 0/1): the predicted rotation comes
/// as matrices `rot [B, 3, 3]` and the rest of v as `rest [B, 13 + P]` (t, s, beta, theta);
/// `size` is the crop side and `scale` the typical weak-perspective scale.
pub fn lparams(rot: Tensor<3>, rest: Tensor<2>, gt: Tensor<2>, has: Tensor<1>, size: f32, scale: f32) -> Tensor<1> {
    let [b, n] = rest.dims();
    let rg = crate::decoder::Decoder::rodrigues(gt.clone().narrow(1, 0, 3));
    let r = (rot - rg).powf_scalar(2.0).reshape([b, 9]).sum_dim(1);
    let d = rest - gt.narrow(1, 3, n);
    let mut w = vec![1.0f32; n];
    w[0] = 10.0 / size;
    w[1] = 10.0 / size;
    w[2] = 10.0 / scale;
    for x in w.iter_mut().skip(3).take(10) {
        *x = 1.0 / 0.03;
    }
    let w = Tensor::<2>::from_data(burn::tensor::TensorData::new(w, [1, n]), &d.device());
    let others = (d * w).powf_scalar(2.0).sum_dim(1);
    let per = (r + others).reshape([b]);
    (per * has.clone()).sum() / has.sum().clamp_min(1.0)
}

/// The finger joints' anatomical ranges as a loss on decoded poses: the joint angles are an
/// affine map of the pose ([`Anatomy::angle_map`]), so the loss is exact and cheap.
#[derive(Clone, Debug)]
pub struct JointRanges {
    /// `[np, 45]`: pose to angles (degrees).
    map: Tensor<2>,
    /// `[1, 45]` each: the angles at zero pose, and the ranges' ends (degrees).
    offset: Tensor<2>,
    lo: Tensor<2>,
    hi: Tensor<2>,
}

impl JointRanges {
    /// The ranges of `model`'s joints for poses in `pose`'s space.
    pub fn new(model: &ManoData, pose: &PoseConfig, device: &Device) -> Result<JointRanges, wildhand_model::Error> {
        let anatomy = Anatomy::new(&HandModel::<f64>::new(model.clone())?)?;
        let (offset, matrix) = anatomy.angle_map(pose);
        let np = pose.space.len();
        let deg = 180.0 / std::f64::consts::PI;
        let matrix = &matrix;
        let map: Vec<f32> = (0..np).flat_map(|c| (0..45).map(move |k| (matrix[k * np + c] * deg) as f32)).collect();
        let row = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [1, 45]), device);
        let ranges: Vec<[f64; 2]> = LIMITS.iter().flat_map(|l| l.ranges()).collect();
        Ok(JointRanges {
            map: Tensor::<2>::from_data(TensorData::new(map, [np, 45]), device),
            offset: row(offset.iter().map(|v| (v * deg) as f32).collect()),
            lo: row(ranges.iter().map(|r| r[0] as f32).collect()),
            hi: row(ranges.iter().map(|r| r[1] as f32).collect()),
        })
    }

    /// The decoded angles `[B, 45]` (degrees) of poses `[B, np]`.
    pub fn angles(&self, pose: Tensor<2>) -> Tensor<2> {
        pose.matmul(self.map.clone()) + self.offset.clone()
    }

    /// Llimits of poses `[B, np]`.
    pub fn loss(&self, pose: Tensor<2>) -> Tensor<1> {
        let a = self.angles(pose);
        let excess = relu(self.lo.clone() - a.clone()) + relu(a - self.hi.clone());
        excess.powf_scalar(2.0).sum_dim(1).mean()
    }
}
