//! The hand model as burn tensors.

use burn::tensor::{Device, Int, Tensor, TensorData};
use wildhand_model::data::{NUM_JOINTS, NUM_POSE, NUM_POSE_FEATURES};
use wildhand_model::keypoints::{OPENPOSE_FROM_MANO, Source};
use wildhand_model::{ManoData, PoseConfig, PoseSpace};

/// The decoder's constants, on one device.
#[derive(Clone, Debug)]
pub struct Decoder {
    nv: usize,
    nb: usize,
    np: usize,
    pca: bool,
    template: Tensor<2>,
    shapedirs: Tensor<2>,
    posedirs: Tensor<2>,
    j_template: Tensor<2>,
    j_shapedirs: Tensor<2>,
    weights: Tensor<2>,
    components: Tensor<2>,
    mean: Tensor<2>,
    parents: [Option<usize>; NUM_JOINTS],
    order: Tensor<1, Int>,
    tips: Tensor<1, Int>,
    device: Device,
}

/// What the decoder returns, batched.
#[derive(Clone, Debug)]
pub struct Decoded {
    /// `[B, V, 3]` posed vertices.
    pub vertices: Tensor<3>,
    /// `[B, 16, 3]` posed joints, MANO order.
    pub joints: Tensor<3>,
    /// `[B, 21, 3]` keypoints, OpenPose order.
    pub keypoints: Tensor<3>,
}

fn t2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(data, [rows, cols]), device)
}

impl Decoder {
    /// The model `data` with pose given as `cfg` says, on `device`.
    pub fn new(data: &ManoData, cfg: &PoseConfig, device: &Device) -> Self {
        let nv = data.num_vertices();
        let nb = data.num_betas;
        let n3 = 3 * nv;
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let mut sd = vec![0.0f32; nb * n3];
        for i in 0..n3 {
            for b in 0..nb {
                sd[b * n3 + i] = data.shapedirs[i * nb + b] as f32;
            }
        }
        let mut pd = vec![0.0f32; NUM_POSE_FEATURES * n3];
        for i in 0..n3 {
            for k in 0..NUM_POSE_FEATURES {
                pd[k * n3 + i] = data.posedirs[i * NUM_POSE_FEATURES + k] as f32;
            }
        }
        let reg = data.j_regressor.to_dense();
        let mut jt = vec![0.0f32; 48];
        let mut js = vec![0.0f32; nb * 48];
        for j in 0..NUM_JOINTS {
            for c in 0..nv {
                let w = reg[j * nv + c];
                if w == 0.0 {
                    continue;
                }
                for d in 0..3 {
                    jt[3 * j + d] += (w * data.v_template[3 * c + d]) as f32;
                    for b in 0..nb {
                        js[b * 48 + 3 * j + d] += (w * data.shapedirs[(3 * c + d) * nb + b]) as f32;
                    }
                }
            }
        }
        let (pca, np) = match cfg.space {
            PoseSpace::Pca(n) => (true, n),
            PoseSpace::AxisAngle => (false, NUM_POSE),
        };
        let comps = if pca { f(&data.hands_components[..np * NUM_POSE]) } else { vec![0.0; NUM_POSE * NUM_POSE] };
        let mean = if cfg.flat_hand_mean { vec![0.0f32; NUM_POSE] } else { f(&data.hands_mean) };
        // Keypoints: gather [16 joints, 5 tips] into OpenPose order.
        let order: Vec<i64> = OPENPOSE_FROM_MANO
            .iter()
            .map(|s| match *s {
                Source::Joint(j) => j as i64,
                Source::Tip(t) => 16 + t as i64,
            })
            .collect();
        let tips: Vec<i64> = data.tips.iter().map(|&t| t as i64).collect();
        Decoder {
            nv,
            nb,
            np,
            pca,
            template: t2(f(&data.v_template), 1, n3, device),
            shapedirs: t2(sd, nb, n3, device),
            posedirs: t2(pd, NUM_POSE_FEATURES, n3, device),
            j_template: t2(jt, 1, 48, device),
            j_shapedirs: t2(js, nb, 48, device),
            weights: t2(f(&data.weights), nv, NUM_JOINTS, device),
            components: t2(comps, if pca { np } else { NUM_POSE }, NUM_POSE, device),
            mean: t2(mean, 1, NUM_POSE, device),
            parents: data.parents,
            order: Tensor::<1, Int>::from_data(TensorData::new(order, [21]), device),
            tips: Tensor::<1, Int>::from_data(TensorData::new(tips, [5]), device),
            device: device.clone(),
        }
    }

    /// The same model that poses only the five fingertip vertices: its `vertices` are the
    /// tips, its joints and keypoints are exact, and it costs a fraction of the full mesh.
    /// For training on keypoints, where no mask needs the surface.
    pub fn keypoints_only(data: &ManoData, cfg: &PoseConfig, device: &Device) -> Self {
        let mut d = Self::new(data, cfg, device);
        let keep: Vec<i64> = data.tips.iter().map(|&t| t as i64).collect();
        let keep3: Vec<i64> = keep.iter().flat_map(|&v| [3 * v, 3 * v + 1, 3 * v + 2]).collect();
        let idx = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v.clone(), [v.len()]), device);
        d.template = d.template.select(1, idx(keep3.clone()));
        d.shapedirs = d.shapedirs.select(1, idx(keep3.clone()));
        d.posedirs = d.posedirs.select(1, idx(keep3));
        d.weights = d.weights.select(0, idx(keep.clone()));
        d.nv = keep.len();
        d.tips = idx((0..keep.len() as i64).collect());
        d
    }

    /// The number of vertices posed.
    pub fn num_vertices(&self) -> usize {
        self.nv
    }

    /// The number of pose values per hand.
    pub fn pose_len(&self) -> usize {
        self.np
    }

    /// The number of shape coefficients.
    pub fn num_betas(&self) -> usize {
        self.nb
    }

    /// Rotation matrices `[N, 3, 3]` of axis-angle rows `[N, 3]` (Rodrigues), smooth at zero.
    pub fn rodrigues(r: Tensor<2>) -> Tensor<3> {
        let n = r.dims()[0];
        let device = r.device();
        let theta = r.clone().powf_scalar(2.0).sum_dim(1).add_scalar(1e-12).sqrt(); // [N, 1]
        let k = r / theta.clone();
        let (kx, ky, kz) = (k.clone().narrow(1, 0, 1), k.clone().narrow(1, 1, 1), k.narrow(1, 2, 1));
        let z = Tensor::<2>::zeros([n, 1], &device);
        let km = Tensor::cat(vec![z.clone(), kz.clone().neg(), ky.clone(), kz, z.clone(), kx.clone().neg(), ky.neg(), kx, z], 1).reshape([n, 3, 3]);
        let eye = Tensor::<2>::eye(3, &device).unsqueeze_dim::<3>(0).repeat_dim(0, n);
        let s = theta.clone().sin().reshape([n, 1, 1]);
        let c = theta.cos().neg().add_scalar(1.0).reshape([n, 1, 1]);
        eye + km.clone() * s + km.clone().matmul(km) * c
    }

    /// M(beta, theta): `betas [B, nb]`, `pose [B, np]`, `global_orient [B, 3]`.
    pub fn forward(&self, betas: Tensor<2>, pose: Tensor<2>, global_orient: Tensor<2>) -> Decoded {
        let b = betas.dims()[0];
        let nv = self.nv;
        let hand = if self.pca { pose.matmul(self.components.clone()) } else { pose } + self.mean.clone();
        let full = Tensor::cat(vec![global_orient, hand], 1).reshape([b * NUM_JOINTS, 3]);
        let rots = Self::rodrigues(full).reshape([b, NUM_JOINTS, 3, 3]);
        let eye = Tensor::<2>::eye(3, &self.device).reshape([1, 1, 3, 3]);
        let feats = (rots.clone().narrow(1, 1, NUM_JOINTS - 1) - eye).reshape([b, NUM_POSE_FEATURES]);
        let vposed = (self.template.clone() + betas.clone().matmul(self.shapedirs.clone()) + feats.matmul(self.posedirs.clone())).reshape([b, nv, 3]);
        let rest = (self.j_template.clone() + betas.matmul(self.j_shapedirs.clone())).reshape([b, NUM_JOINTS, 3, 1]);
        // The kinematic chain.
        let joint = |t: &Tensor<4>, j: usize| -> Tensor<3> { t.clone().narrow(1, j, 1).reshape([b, 3, t.dims()[3]]) };
        let mut world: Vec<Tensor<3>> = Vec::with_capacity(NUM_JOINTS);
        let mut posed: Vec<Tensor<3>> = Vec::with_capacity(NUM_JOINTS);
        let mut skin: Vec<Tensor<3>> = Vec::with_capacity(NUM_JOINTS);
        for j in 0..NUM_JOINTS {
            let (rj, jj) = (joint(&rots, j), joint(&rest, j));
            let (w, o) = match self.parents[j] {
                None => (rj, jj.clone()),
                Some(p) => (world[p].clone().matmul(rj), world[p].clone().matmul(jj.clone() - joint(&rest, p)) + posed[p].clone()),
            };
            let t = o.clone() - w.clone().matmul(jj);
            skin.push(Tensor::cat(vec![w.clone(), t], 2).reshape([b, 1, 12]));
            world.push(w);
            posed.push(o);
        }
        let a = Tensor::cat(skin, 1); // [B, 16, 12]
        // T = W A per vertex: [V, 16] x [16, B * 12].
        let tv = self.weights.clone().matmul(a.swap_dims(0, 1).reshape([NUM_JOINTS, b * 12])).reshape([nv, b, 3, 4]).swap_dims(0, 1).reshape([b * nv, 3, 4]);
        let ones = Tensor::<3>::ones([b, nv, 1], &self.device);
        let vh = Tensor::cat(vec![vposed, ones], 2).reshape([b * nv, 4, 1]);
        let vertices = tv.matmul(vh).reshape([b, nv, 3]);
        let joints = Tensor::cat(posed, 1).reshape([b, NUM_JOINTS, 3]);
        let tips = vertices.clone().select(1, self.tips.clone());
        let keypoints = Tensor::cat(vec![joints.clone(), tips], 1).select(1, self.order.clone());
        Decoded { vertices, joints, keypoints }
    }

    /// The paper's weak-perspective camera: `s Pi(R X) + t` for points `[B, K, 3]`, with
    /// `rot [B, 3]` (axis-angle), `t [B, 2]`, `s [B, 1]`; returns `[B, K, 2]`.
    pub fn project(points: Tensor<3>, rot: Tensor<2>, t: Tensor<2>, s: Tensor<2>) -> Tensor<3> {
        let [b, k, _] = points.dims();
        let r = Self::rodrigues(rot); // [B, 3, 3]
        let rx = points.matmul(r.swap_dims(1, 2)); // [B, K, 3] rows R X
        rx.narrow(2, 0, 2) * s.reshape([b, 1, 1]) + t.reshape([b, 1, 2]).repeat_dim(1, k)
    }
}
