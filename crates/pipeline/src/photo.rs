//! The photo job: a photo (a path, or its bytes) in, its scene and files out. The command
//! line's `reconstruct`, the Python package and a server all call [`PhotoJob`], with the
//! defaults of [`PhotoOptions::default`].
//!
//! ```no_run
//! use wildhand_pipeline::photo::{PhotoJob, PhotoOptions};
//! let job = PhotoJob::open(PhotoOptions::default(), &wildhand_detect::models::default_dir(), false)?;
//! let out = job.run_path(std::path::Path::new("photo.jpg"))?;
//! println!("{} hand(s)", out.scene.hands.len());
//! out.write(std::path::Path::new("out"), job.options().size, None)?;
//! # Ok::<(), wildhand_pipeline::Error>(())
//! ```

use crate::reconstruct::{DEFAULT_INPUTS, Inputs, Pick, Scene, Solver, Stages, camera_for, pick, pictures, reconstruct};
use crate::{Error, Result};
use image::RgbImage;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use wildhand_detect::Detector;

/// How a photo is reconstructed. `Default` is the shipped defaults, which every caller
/// (the command line, Python, a server) takes from here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhotoOptions {
    /// At most this many hands (1 to [`MAX_HANDS`]).
    pub max_hands: usize,
    /// Which of the found hands to keep.
    pub pick: Pick,
    /// How each hand is solved from its keypoints.
    pub solver: Solver,
    /// What the network reads of each hand.
    pub inputs: Inputs,
    /// The camera's focal length in pixels (else the photo's EXIF 35 mm equivalent, else
    /// the longer side: a 53.13-degree field of view across it).
    pub focal: Option<f64>,
    /// The principal point in pixels (else the image's centre).
    pub principal: Option<[f64; 2]>,
    /// The detector's search when its single pass finds fewer hands than wanted: near-misses
    /// zoomed in, then overlapping tiles up to this level (0: the single pass only).
    pub tiles: usize,
    /// The longer side of overlay.png, pixels (the views' panels are half this).
    pub size: u32,
}

/// The most hands a photo's job looks for.
pub const MAX_HANDS: usize = 16;

impl Default for PhotoOptions {
    fn default() -> Self {
        PhotoOptions { max_hands: 2, pick: Pick::All, solver: Solver::NetFit, inputs: DEFAULT_INPUTS, focal: None, principal: None, tiles: 1, size: 1024 }
    }
}

impl PhotoOptions {
    /// Checks every setting; the error names the setting and its value.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Setting(m));
        if self.max_hands == 0 || self.max_hands > MAX_HANDS {
            return bad(format!("max_hands must be 1 to {MAX_HANDS}, not {}", self.max_hands));
        }
        if !(64..=8192).contains(&self.size) {
            return bad(format!("size must be 64 to 8192 pixels, not {}", self.size));
        }
        if let Some(f) = self.focal
            && !(f.is_finite() && f > 0.0 && f < 1e6)
        {
            return bad(format!("focal must be a positive number of pixels below 1e6, not {f}"));
        }
        if let Some(p) = self.principal
            && !p.iter().all(|x| x.is_finite() && x.abs() < 1e6)
        {
            return bad(format!("principal must be two finite numbers of pixels, not {p:?}"));
        }
        match self.pick {
            Pick::Hand(0) => return bad("hand counts from 1".into()),
            Pick::Box(b) if !(b.iter().all(|x| x.is_finite()) && b[2] > b[0] && b[3] > b[1]) => {
                return bad(format!("box: X1 must exceed X0 and Y1 exceed Y0, not {b:?}"));
            }
            _ => {}
        }
        if self.tiles > 4 {
            return bad(format!("tiles must be 0 to 4, not {}", self.tiles));
        }
        Ok(())
    }
}

/// A photo's page maker: the scene, the photo and the model's faces to one self-contained
/// HTML page (`wildhand_report::photo_page` is the one that ships).
pub type PageMaker = dyn Fn(&Scene, &RgbImage, &[[u32; 3]]) -> std::result::Result<String, String> + Sync;

/// The photo job: the stages and the detector, opened once, and the options.
pub struct PhotoJob {
    stages: Stages<'static>,
    detector: Detector,
    options: PhotoOptions,
}

/// One photo's result: the upright photo and its scene.
pub struct PhotoOutput<'m> {
    /// The photo, turned upright by its EXIF orientation.
    pub image: RgbImage,
    /// Its hands (`hands.json`).
    pub scene: Scene,
    /// The hand model's faces (the meshes' triangles).
    pub faces: &'m [[u32; 3]],
}

impl PhotoJob {
    /// Opens the job: checks `options`, reads the detector's models from `models` (the
    /// lite landmark model with `lite`) on a thread of its own while the network loads.
    pub fn open(options: PhotoOptions, models: &Path, lite: bool) -> Result<PhotoJob> {
        options.check()?;
        let (stages, detector) = open_stages(crate::reconstruct::builtin_right()?, options.solver, options.inputs, models, lite)?;
        Ok(PhotoJob::with(stages, detector, options))
    }

    /// A job from stages and a detector already open (the options are not checked again).
    pub fn with(stages: Stages<'static>, mut detector: Detector, options: PhotoOptions) -> PhotoJob {
        detector.options.max_hands = options.max_hands;
        PhotoJob { stages, detector, options }
    }

    /// The options the job runs with.
    pub fn options(&self) -> &PhotoOptions {
        &self.options
    }

    /// The stages the job solves with.
    pub fn stages(&self) -> &Stages<'static> {
        &self.stages
    }

    /// The scene of an upright photo: every hand the detector finds (those the options'
    /// pick keeps), solved and placed by the camera of the options and `exif_35mm`; `name`
    /// names the photo in the scene and in errors. A photo where the detector finds no hand
    /// is an answer, not an error: its scene has no hands (whatever the pick asks for).
    pub fn scene(&self, img: &RgbImage, exif_35mm: Option<f64>, name: String) -> Result<Scene> {
        scene(&self.stages, &self.detector, &self.options, img, exif_35mm, name)
    }

    /// A photo file's result: read (JPEG or PNG, by its content), turned upright, solved.
    pub fn run_path(&self, path: &Path) -> Result<PhotoOutput<'static>> {
        let photo = wildhand_io::photo::load_photo(path)?;
        let scene = self.scene(&photo.image, photo.focal_35mm, path.display().to_string())?;
        Ok(PhotoOutput { image: photo.image, scene, faces: self.stages.model.faces() })
    }

    /// A photo's bytes' result (an upload): `name` names it in the scene and in errors.
    pub fn run_bytes(&self, bytes: &[u8], name: &str) -> Result<PhotoOutput<'static>> {
        let photo = wildhand_io::photo::decode_photo(bytes, Path::new(name))?;
        let scene = self.scene(&photo.image, photo.focal_35mm, name.to_string())?;
        Ok(PhotoOutput { image: photo.image, scene, faces: self.stages.model.faces() })
    }

    /// The whole job for one photo file: its result written into `dir` (see
    /// [`PhotoOutput::write`]), with the page when `page` is given.
    pub fn reconstruct_into(&self, path: &Path, dir: &Path, page: Option<&PageMaker>) -> Result<(Scene, Vec<String>)> {
        let out = self.run_path(path)?;
        let files = out.write(dir, self.options.size, page)?;
        Ok((out.scene, files))
    }
}

impl PhotoOutput<'_> {
    /// The result's files, in memory, by name: `hand_K.obj` and `hand_K.glb` (each hand's
    /// mesh in the camera's frame), `overlay.png` (the meshes over the photo, `size` px on
    /// the longer side), `views.png` (front, behind and side; none for a scene with no
    /// hands), `hands.json`, and with `page` `index.html`. The page is made first: a scene
    /// it refuses gives no files at all.
    pub fn files(&self, size: u32, page: Option<&PageMaker>) -> Result<Vec<(String, Vec<u8>)>> {
        let faces = self.faces;
        let page = page.map(|p| p(&self.scene, &self.image, faces)).transpose().map_err(|e| Error::Invalid(format!("index.html: {e}")))?;
        let mut files = vec![];
        for (k, h) in self.scene.hands.iter().enumerate() {
            let mesh = h.camera_mesh(faces).unwrap_or_else(|| h.mesh(faces));
            mesh.validate()?;
            files.push((format!("hand_{}.obj", k + 1), mesh.to_obj().into_bytes()));
            files.push((format!("hand_{}.glb", k + 1), mesh.to_glb()));
        }
        let (overlay, views) = pictures(&self.image, &self.scene, faces, size);
        files.push(("overlay.png".into(), wildhand_io::photo::png_rgb(&overlay)));
        if !self.scene.hands.is_empty() {
            files.push(("views.png".into(), wildhand_io::photo::png_rgb(&views)));
        }
        let json = serde_json::to_string_pretty(&self.scene).map_err(|e| Error::Invalid(format!("hands.json: {e}")))? + "\n";
        files.push(("hands.json".into(), json.into_bytes()));
        if let Some(page) = page {
            files.push(("index.html".into(), page.into_bytes()));
        }
        Ok(files)
    }

    /// Writes [`PhotoOutput::files`] into `dir` (created), each atomically; the names
    /// written.
    pub fn write(&self, dir: &Path, size: u32, page: Option<&PageMaker>) -> Result<Vec<String>> {
        let files = self.files(size, page)?;
        // Each write creates the folder when it is missing.
        for (name, bytes) in &files {
            wildhand_io::write_atomic(&dir.join(name), bytes)?;
        }
        Ok(files.into_iter().map(|(n, _)| n).collect())
    }
}

/// [`PhotoJob::scene`] with stages and a detector held elsewhere (a caller that shares one
/// set of stages and models between requests of different options): the detector looks
/// for the options' `max_hands`.
pub fn scene(stages: &Stages<'_>, detector: &Detector, options: &PhotoOptions, img: &RgbImage, exif_35mm: Option<f64>, name: String) -> Result<Scene> {
    let o = options;
    let own;
    let detector = if detector.options.max_hands == o.max_hands {
        detector
    } else {
        // A clone shares the models.
        let mut d = detector.clone();
        d.options.max_hands = o.max_hands;
        own = d;
        &own
    };
    let hands = detector.detect_searching(img, o.tiles).map_err(|e| Error::Invalid(format!("{name}: detector: {e}")))?;
    // Read as the options say, whatever networks the stages hold.
    let found = if hands.is_empty() { vec![] } else { pick(hands.iter().map(|h| stages.found(h, img).read_with(o.inputs)).collect(), o.pick)? };
    let (cam, from) = camera_for(img.width(), img.height(), o.focal, o.principal, exif_35mm);
    reconstruct(stages, &found, o.solver, cam, from, name, (img.width(), img.height()))
}

/// The shipped stages for `model` ([`Stages::with_inputs`]) and the detector of the models in
/// `models` (the lite landmark model with `lite`), its models read on a thread of their own
/// while the network loads.
pub fn open_stages<'m>(model: &'m wildhand_model::HandModel<f64>, solver: Solver, inputs: Inputs, models: &Path, lite: bool) -> Result<(Stages<'m>, Detector)> {
    let (stages, detector) = std::thread::scope(|s| {
        let det = s.spawn(|| Detector::open(models, lite));
        (Stages::with_inputs(model, solver, inputs), det.join())
    });
    let detector = detector.map_err(|_| Error::Invalid("the detector's thread stopped".into()))??;
    Ok((stages?, detector))
}

/// The photos an input names: the photo itself, or a folder's photos (`.png`, `.jpg`,
/// `.jpeg`, in name order); `true` when it is a folder. An empty folder or a missing path
/// is an error naming it.
pub fn photo_inputs(input: &Path) -> Result<(Vec<PathBuf>, bool)> {
    if input.is_dir() {
        let v = wildhand_io::list_files(input, wildhand_io::PHOTO_EXTENSIONS)?;
        if v.is_empty() {
            return Err(Error::Invalid(format!("{}: no .png, .jpg or .jpeg photos in the folder", input.display())));
        }
        Ok((v, true))
    } else if input.is_file() {
        Ok((vec![input.to_path_buf()], false))
    } else {
        Err(Error::Invalid(format!("{}: no such photo or folder", input.display())))
    }
}

/// Where a folder's photo's files go: a folder named for the photo (its file stem) in `out`.
pub fn folder_for(out: &Path, photo: &Path) -> PathBuf {
    out.join(photo.file_stem().unwrap_or_default())
}
