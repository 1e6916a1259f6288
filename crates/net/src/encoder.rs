//! The encoder: a ResNet (18, 34 or 50; He et al. 2016) whose last layer outputs the
//! paper's v = {R (3, axis-angle), t (2), s (1), beta (10), theta (pose components)}, on
//! RGB, RGB plus 21 keypoint heat maps, or heat maps alone. The last layer starts at (near)
//! zero weights with a bias that makes the first prediction the mean hand, centred in the
//! crop at the typical crop scale.

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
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
}

impl InputMode {
    /// Input channels.
    pub fn channels(&self) -> usize {
        match self {
            InputMode::Rgb => 3,
            InputMode::RgbAnd2d => 24,
            InputMode::Only2d => 21,
        }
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
}

impl EncoderConfig {
    /// The paper's settings: ResNet-50 on RGB, 10 pose components, 320 px crops.
    pub fn paper() -> Self {
        // A hand's keypoint box is about 0.17 m; the crop is 2.2 boxes across.
        EncoderConfig { depth: Depth::R50, input: InputMode::Rgb, width: 64, pose_components: 10, size: 320, scale: 320.0 / 2.2 / 0.17 }
    }
    /// The length of v.
    pub fn outputs(&self) -> usize {
        6 + 10 + self.pose_components
    }
    /// The mean-hand v: R = 0, t = the crop centre, s = the typical scale, beta = 0,
    /// theta = 0 (the decoder adds the pose mean).
    pub fn mean_v(&self) -> Vec<f32> {
        let mut v = vec![0.0f32; self.outputs()];
        v[3] = self.size as f32 / 2.0;
        v[4] = self.size as f32 / 2.0;
        v[5] = self.scale;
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

/// The encoder network.
#[derive(Module, Debug)]
pub struct Encoder {
    stem: ConvBn,
    pool: MaxPool2d,
    blocks: Vec<Block>,
    pub(crate) head: Linear,
}

impl Encoder {
    /// A new encoder with the last layer set for the mean hand.
    pub fn new(cfg: &EncoderConfig, device: &Device) -> Self {
        let (counts, bottleneck) = match cfg.depth {
            Depth::R18 => ([2, 2, 2, 2], false),
            Depth::R34 => ([3, 4, 6, 3], false),
            Depth::R50 => ([3, 4, 6, 3], true),
        };
        let w = cfg.width;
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
        let mut head = LinearConfig::new(cin, cfg.outputs()).init(device);
        // Near-zero weights and the mean hand as bias: R = 0, t = centre, s = typical scale,
        // beta = 0, theta = 0 (the pose mean is added by the decoder).
        let weight = head.weight.val().mul_scalar(1e-3).detach();
        head.weight = Param::from_tensor(weight);
        let bias = cfg.mean_v();
        head.bias = Some(Param::from_tensor(Tensor::<1>::from_data(TensorData::new(bias, [cfg.outputs()]), device)));
        Encoder {
            stem: ConvBn::new(cfg.input.channels(), w, 7, 2, device),
            pool: MaxPool2dConfig::new([3, 3]).with_strides([2, 2]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(),
            blocks,
            head,
        }
    }

    /// A new encoder whose initial weights come from `seed` alone. The device's random
    /// generator is global, so seeding and initialising hold one lock: two threads making
    /// encoders at once still get their own seed's weights.
    /// burn initialises parameters lazily, at first use, so every one is touched here,
    /// inside the lock.
    pub fn seeded(cfg: &EncoderConfig, device: &Device, seed: u64) -> Self {
        struct Touch;
        impl burn::module::ModuleVisitor for Touch {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                let _ = param.val();
            }
        }
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
        device.seed(seed);
        let enc = Encoder::new(cfg, device);
        enc.visit(&mut Touch);
        enc
    }

    /// v for a batch of inputs `[B, C, H, W]`: `[B, 6 + 10 + pose components]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let mut y = self.pool.forward(relu(self.stem.forward(x)));
        for b in &self.blocks {
            y = b.forward(y);
        }
        let [n, c, _, _] = y.dims();
        let pooled = burn::tensor::module::adaptive_avg_pool2d(y, [1, 1]).reshape([n, c]);
        self.head.forward(pooled)
    }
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
