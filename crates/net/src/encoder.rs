//! The encoder: a ResNet (18, 34 or 50; He et al. 2016) whose last layer outputs the
//! paper's v = {R (3, axis-angle), t (2), s (1), beta (10), theta (pose components)}, on
//! RGB, RGB plus 21 keypoint heat maps, or heat maps alone; or, for the 2D input given as
//! keypoint coordinates, a residual MLP. R can also be the continuous 6D representation of
//! Zhou et al. (CVPR 2019): two columns of the matrix, made orthonormal by Gram-Schmidt.
//! The last layer starts at (near) zero weights with a bias that makes the first prediction
//! the mean hand, centred in the crop at the typical crop scale.

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};

/// Which ResNet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Depth {
    /// ResNet-18 (basic blocks 2, 2, 2, 2).
    R18,
    /// ResNet-34 (basic blocks 3, 4, 6, 3), as the paper's release.
    R34,
    /// ResNet-50 (bottlenecks 3, 4, 6, 3), the paper's.
    R50,
    /// A residual MLP of this many blocks (for the keypoint inputs).
    Mlp(usize),
}

/// What the encoder sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputMode {
    /// The RGB crop (3 channels).
    Rgb,
    /// RGB and 21 keypoint heat maps (24 channels).
    RgbAnd2d,
    /// The 21 heat maps alone.
    Only2d,
    /// The 2D input as the 21 keypoints themselves: `(x, y, confidence)` each, with x and y
    /// the crop position scaled so that the 2.2x keypoint box spans about [-1, 1]
    /// (see [`keypoint_features`]); a `[B, 63, 1, 1]` tensor.
    Keypoints,
    /// The keypoints and the landmark model's relative depth of each: `(x, y, z,
    /// confidence)`, z in the same unit as x and y (see [`keypoint_depth_features`]); a
    /// `[B, 84, 1, 1]` tensor.
    KeypointsDepth,
}

impl InputMode {
    /// Input channels.
    pub fn channels(&self) -> usize {
        match self {
            InputMode::Rgb => 3,
            InputMode::RgbAnd2d => 24,
            InputMode::Only2d => 21,
            InputMode::Keypoints => 63,
            InputMode::KeypointsDepth => 84,
        }
    }
    /// Whether the input is keypoint features (an MLP's, no image planes).
    pub fn is_keypoints(&self) -> bool {
        matches!(self, InputMode::Keypoints | InputMode::KeypointsDepth)
    }
    /// The input's side for a crop of `size` pixels (1 for keypoint features).
    pub fn side(&self, size: usize) -> usize {
        if self.is_keypoints() { 1 } else { size }
    }
}

/// How the network outputs the camera rotation R.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationHead {
    /// Axis-angle (3 values), the paper's.
    AxisAngle,
    /// Two columns of R (6 values), orthonormalised (Zhou et al. 2019).
    SixD,
}

/// Where each part of v sits: `[R (3 or 6), t (2), s (1), beta (10), theta (P)]`. The one
/// owner of v's layout: encoder, losses, trainer and predictor all index v through it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VLayout {
    /// Values of R.
    pub rot: usize,
    /// Pose components.
    pub pose: usize,
}

impl VLayout {
    /// The layout of a rotation head and pose length.
    pub fn new(head: RotationHead, pose: usize) -> Self {
        VLayout { rot: if head == RotationHead::SixD { 6 } else { 3 }, pose }
    }
    /// The offset of t.
    pub fn t(&self) -> usize {
        self.rot
    }
    /// The offset of s.
    pub fn s(&self) -> usize {
        self.rot + 2
    }
    /// The offset of beta.
    pub fn betas(&self) -> usize {
        self.rot + 3
    }
    /// The offset of theta.
    pub fn pose_at(&self) -> usize {
        self.rot + 13
    }
    /// The length of v.
    pub fn len(&self) -> usize {
        self.rot + 13 + self.pose
    }
    /// Never empty.
    pub fn is_empty(&self) -> bool {
        false
    }
    /// R `[B, 3, 3]` of v `[B, len]` (Rodrigues, or Gram-Schmidt for 6D).
    pub fn rotation(&self, v: Tensor<2>) -> Tensor<3> {
        if self.rot == 3 {
            return crate::decoder::Decoder::rodrigues(v.narrow(1, 0, 3));
        }
        let [b, _] = v.dims();
        let unit = |x: Tensor<2>| x.clone() / x.powf_scalar(2.0).sum_dim(1).add_scalar(1e-12).sqrt();
        let (a1, a2) = (v.clone().narrow(1, 0, 3), v.narrow(1, 3, 3));
        let b1 = unit(a1);
        let b2 = unit(a2.clone() - b1.clone() * (b1.clone() * a2).sum_dim(1));
        let c = |x: &Tensor<2>, i: usize| x.clone().narrow(1, i, 1);
        let b3 = Tensor::cat(vec![c(&b1, 1) * c(&b2, 2) - c(&b1, 2) * c(&b2, 1), c(&b1, 2) * c(&b2, 0) - c(&b1, 0) * c(&b2, 2), c(&b1, 0) * c(&b2, 1) - c(&b1, 1) * c(&b2, 0)], 1);
        // Rows b1, b2, b3 are R's columns: transpose.
        Tensor::cat(vec![b1, b2, b3], 1).reshape([b, 3, 3]).swap_dims(1, 2)
    }
    /// R (row-major) of one v on the CPU, as [`VLayout::rotation`] computes it.
    pub fn rotation_cpu(&self, v: &[f64]) -> [f64; 9] {
        if self.rot == 3 {
            return wildhand_model::rotation::rodrigues(&[v[0], v[1], v[2]]);
        }
        let unit = |x: [f64; 3]| {
            let n = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + 1e-12).sqrt();
            [x[0] / n, x[1] / n, x[2] / n]
        };
        let b1 = unit([v[0], v[1], v[2]]);
        let a2 = [v[3], v[4], v[5]];
        let d = b1[0] * a2[0] + b1[1] * a2[1] + b1[2] * a2[2];
        let b2 = unit([a2[0] - d * b1[0], a2[1] - d * b1[1], a2[2] - d * b1[2]]);
        let b3 = [b1[1] * b2[2] - b1[2] * b2[1], b1[2] * b2[0] - b1[0] * b2[2], b1[0] * b2[1] - b1[1] * b2[0]];
        [b1[0], b2[0], b3[0], b1[1], b2[1], b3[1], b1[2], b2[2], b3[2]]
    }
}

/// Encoder settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderConfig {
    /// The ResNet.
    pub depth: Depth,
    /// The input.
    pub input: InputMode,
    /// Width of the first stage (64 in ResNets; smaller for tests).
    pub width: usize,
    /// Pose components predicted (10 in the paper, 6 in its release).
    pub pose_components: usize,
    /// Crop side (pixels): the mean prediction centres the hand at `size / 2`.
    pub size: usize,
    /// Mean weak-perspective scale (pixels per metre) of the hand in a crop.
    pub scale: f32,
    /// How R is output.
    pub rotation: RotationHead,
}

impl EncoderConfig {
    /// The paper's settings: ResNet-50 on RGB, 10 pose components, 320 px crops.
    pub fn paper() -> Self {
        EncoderConfig {
            depth: Depth::R50,
            input: InputMode::Rgb,
            width: 64,
            pose_components: 10,
            size: wildhand_model::camera::CROP_SIDE as usize,
            scale: wildhand_model::camera::CROP_SIDE as f32 / wildhand_model::camera::CROP_SCALE as f32 / wildhand_model::camera::TYPICAL_HAND_M as f32,
            rotation: RotationHead::AxisAngle,
        }
    }
    /// Where each part of v sits.
    pub fn layout(&self) -> VLayout {
        VLayout::new(self.rotation, self.pose_components)
    }
    /// The length of v.
    pub fn outputs(&self) -> usize {
        self.layout().len()
    }
    /// The shape of one input `[C, H, W]`.
    pub fn input_shape(&self) -> [usize; 3] {
        let side = self.input.side(self.size);
        [self.input.channels(), side, side]
    }
    /// The number of values in one input.
    pub fn input_len(&self) -> usize {
        self.input_shape().iter().product()
    }
    /// The mean-hand v: R = identity, t = the crop centre, s = the typical scale, beta = 0,
    /// theta = 0 (the decoder adds the pose mean).
    pub fn mean_v(&self) -> Vec<f32> {
        let l = self.layout();
        let mut v = vec![0.0f32; l.len()];
        if l.rot == 6 {
            v[0] = 1.0;
            v[4] = 1.0;
        }
        v[l.t()] = self.size as f32 / 2.0;
        v[l.t() + 1] = self.size as f32 / 2.0;
        v[l.s()] = self.scale;
        v
    }
}

#[derive(Module, Debug)]
struct ConvBn {
    conv: Conv2d,
    bn: BatchNorm,
}

impl ConvBn {
    fn new(cin: usize, cout: usize, k: usize, stride: usize, device: &Device) -> Self {
        let p = k / 2;
        ConvBn {
            conv: Conv2dConfig::new([cin, cout], [k, k]).with_stride([stride, stride]).with_padding(PaddingConfig2d::Explicit(p, p, p, p)).with_bias(false).init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.bn.forward(self.conv.forward(x))
    }
}

#[derive(Module, Debug)]
struct Block {
    convs: Vec<ConvBn>,
    down: Option<ConvBn>,
}

impl Block {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let skip = match &self.down {
            Some(d) => d.forward(x.clone()),
            None => x.clone(),
        };
        let n = self.convs.len();
        let mut y = x;
        for (i, c) in self.convs.iter().enumerate() {
            y = c.forward(y);
            if i + 1 < n {
                y = relu(y);
            }
        }
        relu(y + skip)
    }
}

#[derive(Module, Debug)]
struct MlpBlock {
    norm: LayerNorm,
    a: Linear,
    b: Linear,
}

impl MlpBlock {
    fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        x.clone() + self.b.forward(relu(self.a.forward(self.norm.forward(x))))
    }
}

/// The residual MLP: a linear layer up to the width, pre-norm residual blocks, a norm.
#[derive(Module, Debug)]
struct Mlp {
    input: Linear,
    blocks: Vec<MlpBlock>,
    norm: LayerNorm,
}

impl Mlp {
    fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let mut y = relu(self.input.forward(x));
        for b in &self.blocks {
            y = b.forward(y);
        }
        self.norm.forward(y)
    }
}

/// The encoder network.
#[derive(Module, Debug)]
pub struct Encoder {
    stem: Option<ConvBn>,
    pool: MaxPool2d,
    blocks: Vec<Block>,
    mlp: Option<Mlp>,
    pub(crate) head: Linear,
}

impl Encoder {
    /// A new encoder with the last layer set for the mean hand.
    pub fn new(cfg: &EncoderConfig, device: &Device) -> Self {
        let w = cfg.width;
        let pool = MaxPool2dConfig::new([3, 3]).with_strides([2, 2]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init();
        let (counts, bottleneck) = match cfg.depth {
            Depth::R18 => ([2, 2, 2, 2], false),
            Depth::R34 => ([3, 4, 6, 3], false),
            Depth::R50 => ([3, 4, 6, 3], true),
            Depth::Mlp(n) => {
                let lin = |a: usize, b: usize| LinearConfig::new(a, b).init(device);
                let blocks = (0..n).map(|_| MlpBlock { norm: LayerNormConfig::new(w).init(device), a: lin(w, w), b: lin(w, w) }).collect();
                let mlp = Mlp { input: lin(cfg.input_len(), w), blocks, norm: LayerNormConfig::new(w).init(device) };
                return Encoder { stem: None, pool, blocks: vec![], mlp: Some(mlp), head: Self::head(cfg, w, device) };
            }
        };
        let expansion = if bottleneck { 4 } else { 1 };
        let mut blocks = vec![];
        let mut cin = w;
        for (stage, &n) in counts.iter().enumerate() {
            let mid = w << stage;
            let cout = mid * expansion;
            for i in 0..n {
                let stride = if i == 0 && stage > 0 { 2 } else { 1 };
                let convs = if bottleneck {
                    vec![ConvBn::new(cin, mid, 1, 1, device), ConvBn::new(mid, mid, 3, stride, device), ConvBn::new(mid, cout, 1, 1, device)]
                } else {
                    vec![ConvBn::new(cin, mid, 3, stride, device), ConvBn::new(mid, cout, 3, 1, device)]
                };
                let down = (stride != 1 || cin != cout).then(|| ConvBn::new(cin, cout, 1, stride, device));
                blocks.push(Block { convs, down });
                cin = cout;
            }
        }
        Encoder { stem: Some(ConvBn::new(cfg.input.channels(), w, 7, 2, device)), pool, blocks, mlp: None, head: Self::head(cfg, cin, device) }
    }

    /// The last layer: near-zero weights and the mean hand as bias (R = identity, t =
    /// centre, s = typical scale, beta = 0, theta = 0; the decoder adds the pose mean).
    fn head(cfg: &EncoderConfig, cin: usize, device: &Device) -> Linear {
        let mut head = LinearConfig::new(cin, cfg.outputs()).init(device);
        let weight = head.weight.val().mul_scalar(1e-3).detach();
        head.weight = Param::from_tensor(weight);
        let bias = cfg.mean_v();
        head.bias = Some(Param::from_tensor(Tensor::<1>::from_data(TensorData::new(bias, [cfg.outputs()]), device)));
        head
    }

    /// A new encoder whose initial weights come from `seed` alone. The device's random
    /// generator is global, so seeding and initialising hold one lock: two threads making
    /// encoders at once still get their own seed's weights.
    /// burn initialises parameters lazily, at first use, so every one is touched here,
    /// inside the lock.
    pub fn seeded(cfg: &EncoderConfig, device: &Device, seed: u64) -> Self {
        with_seed(device, seed, || Encoder::new(cfg, device))
    }

    /// v for a batch of inputs `[B, C, H, W]`: `[B, v's length]` (see [`VLayout`]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let [n, c, h, w] = x.dims();
        let mut y = match &self.stem {
            Some(stem) => self.pool.forward(relu(stem.forward(x))),
            None => {
                let flat = x.reshape([n, c * h * w]);
                let feats = match &self.mlp {
                    Some(m) => m.forward(flat),
                    None => flat,
                };
                return self.head.forward(feats);
            }
        };
        for b in &self.blocks {
            y = b.forward(y);
        }
        let [n, c, _, _] = y.dims();
        let pooled = burn::tensor::module::adaptive_avg_pool2d(y, [1, 1]).reshape([n, c]);
        self.head.forward(pooled)
    }
}

/// A module made by `make` with the device's generator seeded by `seed`, every parameter
/// drawn before the lock that seeding and drawing share is released (burn draws lazily, at
/// first use): two threads making modules at once still get their own seed's weights.
pub fn with_seed<M: Module>(device: &Device, seed: u64, make: impl FnOnce() -> M) -> M {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    let m = make();
    m.visit(&mut Touch);
    m
}

/// 21 Gaussian heat maps `[21, size, size]` (row-major) for keypoints in pixels; missing
/// keypoints (`visible[i] == false`) give empty maps.
pub fn heatmaps(points: &[[f64; 2]], visible: &[bool], size: usize, sigma: f64) -> Vec<f32> {
    let mut out = vec![0.0f32; 21 * size * size];
    for (k, p) in points.iter().enumerate().take(21) {
        if !visible.get(k).copied().unwrap_or(false) {
            continue;
        }
        for y in 0..size {
            for x in 0..size {
                let d2 = (x as f64 - p[0]).powi(2) + (y as f64 - p[1]).powi(2);
                out[(k * size + y) * size + x] = (-d2 / (2.0 * sigma * sigma)).exp() as f32;
            }
        }
    }
    out
}

/// The position scale of [`keypoint_features`]: crop pixels per unit, so that the 2.2x
/// keypoint box's half-side (size / 4.4) is 1.
pub fn keypoint_unit(size: usize) -> f64 {
    size as f64 / 4.4
}

/// The [`InputMode::Keypoints`] input `[63]` of keypoints in crop pixels: per keypoint
/// `((u - size/2) / unit, (v - size/2) / unit, c)` with `unit = size / 4.4`, and all three 0
/// for a keypoint whose confidence is 0 (missing). Any positive confidence reads as 1: the
/// network was trained on kept and dropped keypoints only, while detectors' confidences are
/// on scales of their own (the fit still weighs by them).
pub fn keypoint_features(points: &[[f64; 2]], confidence: &[f64], size: usize) -> Vec<f32> {
    let (half, unit) = (size as f64 / 2.0, keypoint_unit(size));
    let mut out = vec![0.0f32; 63];
    for k in 0..21 {
        let c = confidence.get(k).copied().unwrap_or(0.0);
        let p = points.get(k).copied().unwrap_or([0.0; 2]);
        if c.is_nan() || c <= 0.0 || !p.iter().all(|x| x.is_finite()) {
            continue;
        }
        out[3 * k] = ((p[0] - half) / unit) as f32;
        out[3 * k + 1] = ((p[1] - half) / unit) as f32;
        out[3 * k + 2] = 1.0;
    }
    out
}

/// The [`InputMode::KeypointsDepth`] input `[84]`: per keypoint `(x, y, z, c)` with x, y
/// and c as in [`keypoint_features`] and `z = depth / unit`, the relative depth (crop
/// pixels) taken about the mean of the 21; all four 0 for a missing keypoint.
pub fn keypoint_depth_features(points: &[[f64; 2]], confidence: &[f64], depth: &[f64], size: usize) -> Vec<f32> {
    let xy = keypoint_features(points, confidence, size);
    let unit = keypoint_unit(size);
    let ok = depth.len() == 21 && depth.iter().all(|z| z.is_finite());
    let mean = if ok { depth.iter().sum::<f64>() / 21.0 } else { 0.0 };
    let mut out = vec![0.0f32; 84];
    for k in 0..21 {
        if xy[3 * k + 2] == 0.0 {
            continue;
        }
        out[4 * k] = xy[3 * k];
        out[4 * k + 1] = xy[3 * k + 1];
        out[4 * k + 2] = if ok { ((depth[k] - mean) / unit) as f32 } else { 0.0 };
        out[4 * k + 3] = 1.0;
    }
    out
}
