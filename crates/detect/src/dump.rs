//! The models' tensors of one photo's single pass, written as NumPy files for a side-by-side
//! comparison with Google's runtime (`wildhand detect --dump DIR`): the palm model's input
//! and outputs, the hand regions, and each landmark model's input and outputs.

use crate::pipeline::{hand_region, letterbox, warp};
use crate::{Detector, Error, Hand};
use image::RgbImage;
use std::path::Path;
use wildhand_io::write_atomic;
use wildhand_model::io::npy::{Array, DType, to_npy};

fn npy(path: &Path, shape: Vec<usize>, data: &[f32]) -> Result<(), Error> {
    Ok(write_atomic(path, &to_npy(&Array::new(shape, DType::F32, data.iter().map(|&x| x as f64).collect())))?)
}

impl Detector {
    /// The single pass over `img` (no search), with every model's tensors written into
    /// `dir` (made if missing): `palm_input.npy`, `palm_regressors.npy` (1 x 2016 x 18),
    /// `palm_scores.npy`, `regions.json` (centre, side, rotation per palm), and per palm K
    /// `landmark_input_K.npy` and `landmark_output_K.npy` (63 landmarks, presence,
    /// handedness, 63 world landmarks).
    pub fn detect_dumping(&self, img: &RgbImage, dir: &Path) -> Result<Vec<Hand>, Error> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let lb = letterbox(img);
        let input = warp(img, &lb, 192);
        let (reg, sc) = self.run_palm(&input)?;
        npy(&dir.join("palm_input.npy"), input.shape.clone(), &input.data)?;
        npy(&dir.join("palm_regressors.npy"), vec![1, 2016, 18], &reg)?;
        npy(&dir.join("palm_scores.npy"), vec![1, 2016, 1], &sc)?;
        let palms = self.palms_with(img, 1)?;
        let regions: Vec<_> = palms.iter().map(hand_region).collect();
        let rj: Vec<[f64; 4]> = regions.iter().map(|r| [r.cx, r.cy, r.w, r.rotation]).collect();
        let path = dir.join("regions.json");
        write_atomic(&path, serde_json::to_string(&rj).map_err(|err| wildhand_io::Error::Json { path: path.clone(), err })?.as_bytes())?;
        let mut hands = vec![];
        for (k, p) in palms.iter().enumerate() {
            let r = regions[k];
            let li = warp(img, &r, 224);
            let (lm, pres, hand, world) = self.run_landmark(&li)?;
            npy(&dir.join(format!("landmark_input_{k}.npy")), li.shape.clone(), &li.data)?;
            let mut out = lm.clone();
            out.extend([pres, hand]);
            out.extend(world);
            npy(&dir.join(format!("landmark_output_{k}.npy")), vec![128], &out)?;
            let h = self.landmarks(img, &r, p.score)?;
            if h.presence >= self.options.presence && hands.len() < self.options.max_hands {
                hands.push(h);
            }
        }
        Ok(hands)
    }
}
