//! The synthetic pre-training data set (the paper's section 3.4): the hand model with
//! theta ~ U[-2, 2]^10 (PCA, mean added), beta ~ U[-0.03, 0.03]^10, a camera rotation drawn
//! uniformly over SO(3), scale and translation framing the hand as the 2.2x keypoint-box
//! crop frames a real one; skin tones across the human range with low-frequency variation,
//! over crops of background photos or procedural textures, optionally partly hidden by
//! occluders. Every image has its own seed, so the data set is the same byte for byte for a
//! seed, however many threads write it.

use crate::raster::{Lambert, Target};
use crate::scene::{Projection, project, vertex_normals};
use crate::{Error, Result};
use image::{GrayImage, RgbImage};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use wildhand_io::photo::{png_gray, png_rgb};
use wildhand_io::write_atomic;
use wildhand_model::camera::{WeakPerspective, frame_in_crop, uniform_rotation};
use wildhand_model::rng::{SplitMix64, image_seed};
use wildhand_model::rotation::mat_vec;
use wildhand_model::{HandModel, Params, PoseConfig};

/// Settings of a synthetic data set.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthOptions {
    /// Image side in pixels (320 in the paper).
    pub size: usize,
    /// The base seed.
    pub seed: u64,
    /// Half-range of the PCA pose coefficients.
    pub pose_range: f64,
    /// Half-range of the shape coefficients.
    pub shape_range: f64,
    /// Chance that an image gets occluders (0 = none, no visible masks written).
    pub occluders: f64,
    /// Supersampling per axis for the image (the mask is always exact at pixel centres).
    pub antialias: usize,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions { size: wildhand_model::camera::CROP_SIDE as usize, seed: 0, pose_range: 2.0, shape_range: 0.03, occluders: 0.0, antialias: 2 }
    }
}

/// What a synthetic sample's line of `labels.jsonl` ([`wildhand_data::labels::LabelLine`])
/// holds: every field present.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Label {
    /// The image, relative to the data set folder.
    pub image: String,
    /// The hand's full silhouette (occlusion-aware: hidden hand pixels count).
    pub mask: String,
    /// The visible hand pixels, when the image has occluders.
    pub visible_mask: Option<String>,
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// The 10 PCA pose coefficients (hands_mean added when posing).
    pub pose: Vec<f64>,
    /// The camera rotation R (axis-angle, about the origin, model posed with zero global_orient).
    pub rot: [f64; 3],
    /// Image translation (pixels).
    pub t: [f64; 2],
    /// Scale (pixels per metre).
    pub s: f64,
    /// `s Pi(R J) + t`, 21 keypoints in OpenPose order, image pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// Always false: synthetic hands are right hands.
    pub is_left: bool,
}

impl Label {
    /// The line of `labels.jsonl`.
    pub fn to_line(&self) -> wildhand_data::labels::LabelLine {
        wildhand_data::labels::LabelLine {
            image: self.image.clone(),
            mask: Some(self.mask.clone()),
            visible_mask: self.visible_mask.clone(),
            joints2d: Some(self.joints2d.clone()),
            joints3d: Some(self.joints3d.clone()),
            betas: Some(self.betas.clone()),
            pose: Some(self.pose.clone()),
            rot: Some(self.rot),
            t: Some(self.t),
            s: Some(self.s),
            is_left: self.is_left,
            ..Default::default()
        }
    }

    /// A synthetic sample's label from its line, or the first field it lacks.
    pub fn from_line(l: wildhand_data::labels::LabelLine) -> std::result::Result<Label, String> {
        let need = |name: &str| format!("no '{name}' (not a synthetic data set's line)");
        Ok(Label {
            mask: l.mask.ok_or_else(|| need("mask"))?,
            visible_mask: l.visible_mask,
            betas: l.betas.ok_or_else(|| need("betas"))?,
            pose: l.pose.ok_or_else(|| need("pose"))?,
            rot: l.rot.ok_or_else(|| need("rot"))?,
            t: l.t.ok_or_else(|| need("t"))?,
            s: l.s.ok_or_else(|| need("s"))?,
            joints2d: l.joints2d.ok_or_else(|| need("joints2d"))?,
            joints3d: l.joints3d.ok_or_else(|| need("joints3d"))?,
            is_left: l.is_left,
            image: l.image,
        })
    }
}

/// Background sources.
pub enum Backgrounds {
    /// Procedural textures.
    Procedural,
    /// Random crops of these photos.
    Photos(Vec<RgbImage>),
}

impl Backgrounds {
    /// The photos of `dir` when given ([`Backgrounds::from_dir`]), else procedural textures.
    pub fn from_option(dir: Option<&Path>) -> Result<Backgrounds> {
        dir.map_or(Ok(Backgrounds::Procedural), Backgrounds::from_dir)
    }

    /// Loads every PNG or JPEG in a folder.
    pub fn from_dir(dir: &Path) -> Result<Backgrounds> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| Error::file(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(Error::file(dir, "no PNG or JPEG background images in the folder"));
        }
        Ok(Backgrounds::Photos(files.iter().map(|f| wildhand_io::photo::load_rgb(f)).collect::<Result<_, _>>()?))
    }

    /// A background image of `size` pixels.
    pub fn draw(&self, size: usize, rng: &mut SplitMix64) -> RgbImage {
        match self {
            Backgrounds::Procedural => procedural(size, rng),
            Backgrounds::Photos(p) => {
                let src = &p[(rng.uniform() * p.len() as f64) as usize % p.len()];
                photo_crop(src, size, rng)
            }
        }
    }
}

fn photo_crop(src: &RgbImage, size: usize, rng: &mut SplitMix64) -> RgbImage {
    let (w, h) = (src.width() as f64, src.height() as f64);
    let side = (w.min(h) * rng.range(0.3, 1.0)).max(1.0);
    let (x, y) = (rng.range(0.0, w - side + 1.0).floor(), rng.range(0.0, h - side + 1.0).floor());
    let flip = rng.uniform() < 0.5;
    let k = side / size as f64;
    // Bilinear taps per column and per row, computed once.
    let taps = |i: usize, origin: f64, limit: f64, mirror: bool| -> (usize, usize, f32) {
        let u = if mirror { size as f64 - 1.0 - i as f64 } else { i as f64 };
        let s = (origin + (u + 0.5) * k - 0.5).clamp(0.0, limit - 1.0);
        let i0 = s.floor() as usize;
        (i0, (i0 + 1).min(limit as usize - 1), (s - i0 as f64) as f32)
    };
    let cols: Vec<_> = (0..size).map(|i| taps(i, x, w, flip)).collect();
    let rows: Vec<_> = (0..size).map(|i| taps(i, y, h, false)).collect();
    let (raw, stride) = (src.as_raw(), src.width() as usize * 3);
    let mut out = vec![0u8; size * size * 3];
    for (py, &(y0, y1, fy)) in rows.iter().enumerate() {
        let (r0, r1) = (&raw[y0 * stride..(y0 + 1) * stride], &raw[y1 * stride..(y1 + 1) * stride]);
        let dst = &mut out[py * size * 3..(py + 1) * size * 3];
        for (px, &(x0, x1, fx)) in cols.iter().enumerate() {
            for j in 0..3 {
                let (a, b) = (r0[x0 * 3 + j] as f32, r0[x1 * 3 + j] as f32);
                let (c, d) = (r1[x0 * 3 + j] as f32, r1[x1 * 3 + j] as f32);
                let v = (a + (b - a) * fx) * (1.0 - fy) + (c + (d - c) * fx) * fy;
                dst[px * 3 + j] = (v + 0.5) as u8;
            }
        }
    }
    RgbImage::from_raw(size as u32, size as u32, out).unwrap_or_else(|| RgbImage::new(size as u32, size as u32))
}

fn random_color(rng: &mut SplitMix64) -> [f32; 3] {
    [rng.uniform() as f32, rng.uniform() as f32, rng.uniform() as f32]
}

/// A procedural texture: a two-colour gradient, soft blobs, stripes and grain.
fn procedural(size: usize, rng: &mut SplitMix64) -> RgbImage {
    let (c0, c1) = (random_color(rng), random_color(rng));
    let ang = rng.range(0.0, std::f64::consts::TAU);
    let (dx, dy) = (ang.cos() as f32, ang.sin() as f32);
    let blobs: Vec<([f32; 2], f32, [f32; 3], f32)> = (0..(3 + (rng.uniform() * 6.0) as usize))
        .map(|_| {
            let c = [rng.range(0.0, size as f64) as f32, rng.range(0.0, size as f64) as f32];
            (c, rng.range(0.05, 0.35) as f32 * size as f32, random_color(rng), rng.range(0.3, 0.9) as f32)
        })
        .collect();
    let stripe = (rng.range(4.0, 40.0) as f32, rng.range(0.0, 0.15) as f32, rng.range(0.0, std::f64::consts::TAU) as f32);
    let mut grain = SplitMix64::new(rng.next_u64());
    let n = size as f32;
    // The gradient and blobs are smooth: evaluate them on a coarse grid (every 4 pixels)
    // and interpolate; stripes and grain are per pixel.
    let step = 4usize;
    let m = size / step + 2;
    let mut coarse = vec![[0.0f32; 3]; m * m];
    for gy in 0..m {
        for gx in 0..m {
            let (fx, fy) = ((gx * step) as f32, (gy * step) as f32);
            let g = (((fx - n / 2.0) * dx + (fy - n / 2.0) * dy) / n + 0.5).clamp(0.0, 1.0);
            let mut c = [c0[0] * (1.0 - g) + c1[0] * g, c0[1] * (1.0 - g) + c1[1] * g, c0[2] * (1.0 - g) + c1[2] * g];
            for (bc, r, col, a) in &blobs {
                let d2 = ((fx - bc[0]).powi(2) + (fy - bc[1]).powi(2)) / (r * r);
                let w = a * (-d2).exp();
                for j in 0..3 {
                    c[j] = c[j] * (1.0 - w) + col[j] * w;
                }
            }
            coarse[gy * m + gx] = c;
        }
    }
    let (sa, ca) = stripe.2.sin_cos();
    let mut out = vec![0u8; size * size * 3];
    for y in 0..size {
        let (gy, fy) = (y / step, (y % step) as f32 / step as f32);
        for x in 0..size {
            let (gx, fx) = (x / step, (x % step) as f32 / step as f32);
            let (a, b, c, d) = (coarse[gy * m + gx], coarse[gy * m + gx + 1], coarse[(gy + 1) * m + gx], coarse[(gy + 1) * m + gx + 1]);
            let s = stripe.1 * ((x as f32 * ca + y as f32 * sa) / stripe.0).sin();
            let noise = (grain.uniform() as f32 - 0.5) * 0.04;
            for j in 0..3 {
                let v = (a[j] + (b[j] - a[j]) * fx) * (1.0 - fy) + (c[j] + (d[j] - c[j]) * fx) * fy;
                out[(y * size + x) * 3 + j] = ((v + s + noise).clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            }
        }
    }
    RgbImage::from_raw(size as u32, size as u32, out).unwrap_or_else(|| RgbImage::new(size as u32, size as u32))
}

/// Skin tones from very light to very dark (sRGB in [0, 1]); a hand takes a random point
/// between two neighbours.
const SKIN: [[f32; 3]; 7] = [[0.96, 0.80, 0.69], [0.90, 0.72, 0.60], [0.80, 0.58, 0.45], [0.69, 0.50, 0.36], [0.55, 0.37, 0.26], [0.38, 0.25, 0.17], [0.25, 0.16, 0.11]];

/// Per-vertex skin colours: a base tone and three smooth waves over the surface (a few
/// centimetres long) that vary brightness and redness.
pub fn skin_colors(rest: &[[f64; 3]], rng: &mut SplitMix64) -> Vec<[f32; 3]> {
    let t = rng.range(0.0, (SKIN.len() - 1) as f64);
    let (i, f) = (t.floor() as usize, (t - t.floor()) as f32);
    let j = (i + 1).min(SKIN.len() - 1);
    let base = [0, 1, 2].map(|k| SKIN[i][k] * (1.0 - f) + SKIN[j][k] * f);
    let waves: Vec<([f64; 3], f64, f32, f32)> = (0..3)
        .map(|_| {
            let d = uniform_direction(rng);
            let k = std::f64::consts::TAU / rng.range(0.04, 0.12);
            ([d[0] * k, d[1] * k, d[2] * k], rng.range(0.0, std::f64::consts::TAU), rng.range(0.02, 0.07) as f32, rng.range(-0.04, 0.04) as f32)
        })
        .collect();
    rest.iter()
        .map(|p| {
            let (mut bright, mut red) = (1.0f32, 0.0f32);
            for (w, ph, a, r) in &waves {
                let s = (w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + ph).sin() as f32;
                bright += a * s;
                red += r * s;
            }
            [(base[0] * bright * (1.0 + red)).clamp(0.0, 1.0), (base[1] * bright).clamp(0.0, 1.0), (base[2] * bright * (1.0 - red)).clamp(0.0, 1.0)]
        })
        .collect()
}

fn uniform_direction(rng: &mut SplitMix64) -> [f64; 3] {
    let v = [rng.normal(), rng.normal(), rng.normal()];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-12);
    [v[0] / n, v[1] / n, v[2] / n]
}

/// One rendered sample before it is written.
pub struct Sample {
    /// The label (paths filled in by the writer).
    pub label: Label,
    /// The image.
    pub image: RgbImage,
    /// The full silhouette (255 = hand).
    pub mask: GrayImage,
    /// The visible part, when occluded.
    pub visible: Option<GrayImage>,
}

thread_local! {
    /// One render target per worker thread, reused from image to image.
    static TARGET: std::cell::RefCell<Option<Target>> = const { std::cell::RefCell::new(None) };
}

/// Renders sample `index`.
pub fn sample(model: &HandModel<f64>, bg: &Backgrounds, opt: &SynthOptions, index: u64) -> Result<Sample> {
    let mut rng = SplitMix64::new(image_seed(opt.seed, index));
    let cfg = PoseConfig::default();
    let nb = model.num_betas();
    let betas: Vec<f64> = (0..nb).map(|_| rng.range(-opt.shape_range, opt.shape_range)).collect();
    let pose: Vec<f64> = (0..10).map(|_| rng.range(-opt.pose_range, opt.pose_range)).collect();
    let rot = uniform_rotation(&mut rng);
    let out = model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
    let rm = wildhand_model::rotation::rodrigues(&rot);
    let kp: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let joints3d: Vec<[f64; 3]> = kp.iter().map(|p| mat_vec(&rm, p)).collect();
    let size = opt.size;
    let (s, t) = frame_in_crop(&joints3d, size as f64, &mut rng);
    let cam = WeakPerspective { rot, t, s };
    let joints2d: Vec<[f64; 2]> = kp.iter().map(|p| cam.project(p)).collect();
    // Appearance.
    let verts: Vec<[f64; 3]> = out.vertices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let colors = skin_colors(model.data().v_template.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>().as_slice(), &mut rng);
    let light = {
        let d = uniform_direction(&mut rng);
        // Towards the camera's half-space (the camera looks along +z).
        let d = if d[2] > 0.0 { [d[0], d[1], -d[2]] } else { d };
        Lambert { light: [d[0] as f32, d[1] as f32, d[2] as f32], ambient: rng.range(0.3, 0.55) as f32, diffuse: rng.range(0.45, 0.8) as f32 }
    };
    let mut image = bg.draw(size, &mut rng);
    let normals = vertex_normals(&verts, model.faces());
    let mut sv = Vec::with_capacity(verts.len());
    project(&verts, &normals, &colors, &Projection::Weak(cam), &mut sv);
    let frame = TARGET.with(|cell| {
        let mut slot = cell.borrow_mut();
        let reuse = slot.as_ref().is_some_and(|t| t.width == size && t.height == size && t.ss == opt.antialias);
        if reuse {
            if let Some(t) = slot.as_mut() {
                t.clear();
            }
        } else {
            *slot = Some(Target::new(size, size, opt.antialias));
        }
        let target = slot.get_or_insert_with(|| Target::new(size, size, opt.antialias));
        // The hand model's meshes are closed (the built-in one is; MANO's open wrist only
        // loses its inside, which the wrist's rim hides from most views).
        target.cull_back_faces = true;
        target.draw(&sv, model.faces(), &light);
        target.resolve()
    });
    crate::scene::composite(&frame, &mut image, 1.0);
    let mask = GrayImage::from_raw(size as u32, size as u32, frame.mask.iter().map(|&m| m * 255).collect()).ok_or_else(|| Error::Invalid("mask size".into()))?;
    let visible = if rng.uniform() < opt.occluders { Some(occlude(&mut image, &mask, &joints2d, bg, &mut rng)) } else { None };
    let label = Label { image: String::new(), mask: String::new(), visible_mask: None, betas, pose, rot, t, s, joints2d, joints3d, is_left: false };
    Ok(Sample { label, image, mask, visible })
}

/// Draws one or two occluders (ellipses or boxes, filled with a background patch or a
/// colour) near random keypoints; returns the visible hand mask.
fn occlude(img: &mut RgbImage, mask: &GrayImage, kp: &[[f64; 2]], bg: &Backgrounds, rng: &mut SplitMix64) -> GrayImage {
    let size = img.width() as usize;
    let (lo, hi) = kp.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let hand = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let fill = bg.draw(size, rng);
    let mut covered = vec![false; size * size];
    for _ in 0..1 + (rng.uniform() < 0.4) as usize {
        let c = kp[(rng.uniform() * kp.len() as f64) as usize % kp.len()];
        let (rx, ry) = (hand * rng.range(0.12, 0.3), hand * rng.range(0.12, 0.3));
        let ellipse = rng.uniform() < 0.5;
        let solid = if rng.uniform() < 0.5 { Some(random_color(rng)) } else { None };
        for y in 0..size {
            for x in 0..size {
                let (dx, dy) = ((x as f64 - c[0]) / rx, (y as f64 - c[1]) / ry);
                let inside = if ellipse { dx * dx + dy * dy <= 1.0 } else { dx.abs() <= 1.0 && dy.abs() <= 1.0 };
                if inside {
                    covered[y * size + x] = true;
                    let p = match solid {
                        Some(col) => image::Rgb(col.map(|v| (v * 255.0) as u8)),
                        None => *fill.get_pixel(x as u32, y as u32),
                    };
                    img.put_pixel(x as u32, y as u32, p);
                }
            }
        }
    }
    GrayImage::from_fn(size as u32, size as u32, |x, y| {
        let m = mask.get_pixel(x, y).0[0];
        image::Luma([if covered[(y as usize) * size + x as usize] { 0 } else { m }])
    })
}

/// Writes `count` samples into `dir` (`images/`, `masks/`, `visible/`, `labels.jsonl`),
/// in parallel, in chunks so memory stays bounded; `progress` is called with the number
/// done after each chunk. The labels file appears only when every image is written.
pub fn write_dataset(model: &HandModel<f64>, bg: &Backgrounds, opt: &SynthOptions, dir: &Path, count: usize, progress: &(dyn Fn(usize) + Sync)) -> Result<()> {
    write_samples(dir, &["images", "masks", "visible"], count, progress, &|i| {
        let mut s = sample(model, bg, opt, i as u64)?;
        let name = format!("{i:06}.png");
        s.label.image = format!("images/{name}");
        s.label.mask = format!("masks/{name}");
        write_atomic(&dir.join(&s.label.image), &png_rgb(&s.image))?;
        write_atomic(&dir.join(&s.label.mask), &png_gray(&s.mask))?;
        if let Some(v) = &s.visible {
            s.label.visible_mask = Some(format!("visible/{name}"));
            write_atomic(&dir.join(format!("visible/{name}")), &png_gray(v))?;
        }
        Ok(wildhand_data::labels::to_line(&s.label.to_line()))
    })
}

/// The one writer of a rendered data set's folder: clears `dir/labels.jsonl` and every
/// `NNNNNN.png` of `subdirs` left by an earlier run, then makes sample `i`'s files and its
/// label line with `sample(i)`, in parallel, in chunks of 256 so memory stays bounded, the
/// lines in order; `progress` gets the number done after each chunk. The labels file
/// appears (by a rename) only when every sample is written.
pub fn write_samples(dir: &Path, subdirs: &[&str], count: usize, progress: &(dyn Fn(usize) + Sync), sample: &(dyn Fn(usize) -> Result<String> + Sync)) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    let labels_path = dir.join("labels.jsonl");
    // Until this run's labels land, the folder is not a data set.
    if labels_path.exists() {
        std::fs::remove_file(&labels_path).map_err(|e| Error::file(&labels_path, e))?;
    }
    for sub in subdirs {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| Error::file(&d, e))?;
        // A re-run into an old folder leaves none of the old run's images behind: every
        // `NNNNNN.png` here is this run's.
        for e in std::fs::read_dir(&d).map_err(|e| Error::file(&d, e))?.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.len() == 10 && name.ends_with(".png") && name[..6].bytes().all(|b| b.is_ascii_digit()) {
                std::fs::remove_file(e.path()).map_err(|err| Error::file(&e.path(), err))?;
            }
        }
    }
    // labels.jsonl appears only once every image is written: an error on the way leaves none.
    let mut labels = wildhand_io::StreamFile::create(&labels_path)?;
    const CHUNK: usize = 256;
    for start in (0..count).step_by(CHUNK) {
        let end = (start + CHUNK).min(count);
        let lines: Vec<Result<String>> = (start..end).into_par_iter().map(sample).collect();
        for l in lines {
            labels.line(&l?)?;
        }
        progress(end);
    }
    labels.commit()?;
    Ok(())
}

/// A `wildhand synth` (or `wildhand crop`) folder, read back.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The folder.
    pub dir: PathBuf,
    /// One label per sample, in order.
    pub labels: Vec<Label>,
}

impl Dataset {
    /// Reads `dir/labels.jsonl`; a malformed line is an error naming the file and line.
    pub fn open(dir: &Path) -> Result<Dataset> {
        let path = dir.join("labels.jsonl");
        let lines = wildhand_data::labels::read(&path)?;
        let mut labels = vec![];
        for (n, l) in lines {
            let (has2, has3) = (l.joints2d.as_ref().map_or(0, Vec::len), l.joints3d.as_ref().map_or(0, Vec::len));
            if has2 != 21 || has3 != 21 {
                return Err(Error::file(&path, format!("line {}: {has2} 2D and {has3} 3D keypoints, expected 21", n + 1)));
            }
            labels.push(Label::from_line(l).map_err(|e| Error::file(&path, format!("line {}: {e}", n + 1)))?);
        }
        Ok(Dataset { dir: dir.to_path_buf(), labels })
    }
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.labels.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
    /// The image of sample `i`.
    pub fn image(&self, i: usize) -> Result<RgbImage> {
        Ok(wildhand_io::photo::load_rgb(&self.dir.join(&self.labels[i].image))?)
    }
    /// The full (occlusion-aware) mask of sample `i`.
    pub fn mask(&self, i: usize) -> Result<GrayImage> {
        Ok(wildhand_io::photo::load_gray(&self.dir.join(&self.labels[i].mask))?)
    }
}
