//! # wildhand-video
//!
//! A clip's hands: frames decoded by `ffmpeg` or read from a folder ([`io`]), hands tracked
//! from frame to frame as MediaPipe's tracker does ([`track`]), their keypoints and
//! parameters smoothed by One-Euro filters ([`filter`]) and each fit started from the frame
//! before ([`run`]); `frames.jsonl`, an overlay clip and an animated GLB per hand
//! ([`process`]); and clips with a known answer made from an annotated photo ([`clip`]),
//! scored by [`metrics`].
#![deny(missing_docs)]

pub mod clip;
pub mod filter;
pub mod io;
pub mod metrics;
pub mod run;
pub mod track;

use image::RgbImage;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_detect::Detector;
use wildhand_model::mesh_io::AnimatedMesh;
use wildhand_pipeline::reconstruct::Stages;

/// Errors of the video crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the pipeline.
    #[error(transparent)]
    Pipeline(#[from] wildhand_pipeline::Error),
    /// From the fit.
    #[error(transparent)]
    Fit(#[from] wildhand_fit::FitError),
    /// From the hand model (its writers).
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the detector.
    #[error("detector: {0}")]
    Detect(#[from] wildhand_detect::Error),
    /// Bad input, or a program that failed (the message names the file or flag).
    #[error("{0}")]
    Invalid(String),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What [`process`] writes besides `frames.jsonl`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    /// `overlay.mp4` (or `overlay/NNNNNN.png` without ffmpeg): the meshes and keypoints over
    /// the frames.
    pub overlay: bool,
    /// `hand_K.glb`: each track's mesh in the camera's frame, animated.
    pub glb: bool,
    /// The most keys an animated GLB holds (longer tracks are sampled evenly).
    pub glb_max_keys: usize,
}

impl Default for Outputs {
    fn default() -> Outputs {
        Outputs { overlay: true, glb: true, glb_max_keys: 600 }
    }
}

/// `summary.json` (and `video --json`'s line): the run's input, its frames' size, the
/// settings it ran with and what it did. The fields are in name order, as the file has them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryFile {
    /// The frames' height.
    pub height: u32,
    /// The clip or folder read.
    pub input: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// The settings.
    pub settings: run::Settings,
    /// What the run did.
    pub summary: Summary,
    /// The frames' width.
    pub width: u32,
}

/// What a run did: the summary line's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Frames read.
    pub frames: usize,
    /// Hand tracks (hands, each counted once while it is tracked; per frame, the most hands
    /// a frame had).
    pub tracks: usize,
    /// Hands over all frames.
    pub hand_frames: usize,
    /// Frames with no hand.
    pub frames_without_hands: usize,
    /// Frames that could not be solved (their line holds the error).
    pub dropped: usize,
    /// Seconds from the first frame's decoding to the last line written.
    pub seconds: f64,
    /// Frames a second over that time.
    pub fps: f64,
    /// Seconds in each part of the work.
    pub timing: run::Timing,
    /// Seconds waiting for the decoder.
    pub decode_wait: f64,
    /// Seconds the writer thread spent drawing and encoding the overlay.
    pub overlay_seconds: f64,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
    /// The scores against the truth, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scores: Option<Vec<metrics::HandScores>>,
}

/// A track's meshes as they come, kept to at most twice the keys the GLB holds: when full,
/// every other key is dropped and only every `stride`-th frame is kept from then on, so a
/// long clip's memory stays bounded.
struct TrackKeys {
    times: Vec<f64>,
    keys: Vec<Vec<[f64; 3]>>,
    faces: Vec<[u32; 3]>,
    seen: usize,
    stride: usize,
}

impl TrackKeys {
    fn push(&mut self, time: f64, key: Vec<[f64; 3]>, max: usize) {
        if self.seen.is_multiple_of(self.stride) {
            self.times.push(time);
            self.keys.push(key);
            if self.keys.len() >= 2 * max.max(2) {
                self.times = std::mem::take(&mut self.times).into_iter().step_by(2).collect();
                self.keys = std::mem::take(&mut self.keys).into_iter().step_by(2).collect();
                self.stride *= 2;
            }
        }
        self.seen += 1;
    }
}

/// Draws one frame's hands over it: each mesh (weak-perspective, as `overlay.png` draws it),
/// its keypoints and its track's number.
pub fn draw_frame(img: &mut RgbImage, rec: &run::FrameRecord, model_faces: &[[u32; 3]]) {
    for h in &rec.hands {
        let r = &h.hand;
        wildhand_render::overlay::mesh_over(img, &r.vertices, &r.faces(model_faces), r.s, r.t, 0.55);
        wildhand_render::overlay::skeleton(img, &h.keypoints, None, 2.0);
        let b = r.box2d();
        wildhand_render::draw::text(img, b[0] as i64, (b[1] - 14.0) as i64, &format!("{} {}", h.track, if r.is_left { "left" } else { "right" }), 2, [255, 230, 0]);
    }
}

/// Reads every frame of `frames`, finds and follows its hands with `settings`, and writes
/// into `out`: `frames.jsonl` (one [`run::FrameRecord`] a line), and as `outputs` asks
/// `overlay.mp4` and `hand_K.glb` per track. `truth` (the clip's, frame by frame) is scored
/// when given. `progress` hears each frame's number. Nothing is left half-written: the
/// files appear when the run succeeds.
pub fn process(
    stages: &Stages<'_>,
    det: &Detector,
    mut frames: io::Frames,
    settings: &run::Settings,
    out: &Path,
    outputs: Outputs,
    truth: Option<&[clip::TruthFrame]>,
    progress: &dyn Fn(usize),
) -> Result<Summary> {
    if outputs.glb && outputs.glb_max_keys < 2 {
        return Err(Error::Invalid(format!("glb_max_keys must be at least 2, not {}", outputs.glb_max_keys)));
    }
    let info = frames.info;
    std::fs::create_dir_all(out).map_err(|e| Error::Invalid(format!("{}: {e}", out.display())))?;
    let mut tracker = run::Tracker::new(stages, det, settings.clone(), info.width, info.height)?;
    let jsonl = out.join("frames.jsonl");
    let faces = stages.model.data().faces.clone();
    // The writer: JSON lines, and the overlay drawn and encoded, on a thread of its own.
    let (tx, rx) = std::sync::mpsc::sync_channel::<(RgbImage, run::FrameRecord)>(4);
    let sink = if outputs.overlay { Some(io::Sink::create(&out.join("overlay.mp4"), info.width, info.height, info.fps)?) } else { None };
    // frames.jsonl appears only once the whole clip is written: an error on the way leaves none.
    let mut w = wildhand_io::StreamFile::create(&jsonl)?;
    let wfaces = faces.clone();
    let writer = std::thread::spawn(move || -> Result<(wildhand_io::StreamFile, Option<PathBuf>, f64)> {
        let mut sink = sink;
        let mut overlay_s = 0.0;
        for (mut img, rec) in rx {
            let line = serde_json::to_string(&rec).map_err(|e| Error::Invalid(e.to_string()))?;
            w.line(&line)?;
            if let Some(s) = sink.as_mut() {
                let t = Instant::now();
                draw_frame(&mut img, &rec, &wfaces);
                s.push(&img)?;
                overlay_s += t.elapsed().as_secs_f64();
            }
        }
        let t = Instant::now();
        let written = sink.map(|s| s.finish()).transpose()?;
        Ok((w, written, overlay_s + t.elapsed().as_secs_f64()))
    });
    let t0 = Instant::now();
    let mut decode_wait = 0.0;
    let mut answers = vec![];
    let mut keys: BTreeMap<usize, TrackKeys> = BTreeMap::new();
    let mut ids = std::collections::BTreeSet::new();
    let (mut n, mut hand_frames, mut empty, mut dropped) = (0usize, 0usize, 0usize, 0usize);
    let result = (|| -> Result<()> {
        loop {
            let t = Instant::now();
            let Some(img) = frames.next_frame() else { break };
            decode_wait += t.elapsed().as_secs_f64();
            let img = img?;
            let time = n as f64 / info.fps;
            let rec = match tracker.step(&img, time) {
                Ok(r) => r,
                Err(e) => {
                    dropped += 1;
                    run::FrameRecord { frame: n, time, hands: vec![], error: Some(e.to_string()) }
                }
            };
            hand_frames += rec.hands.len();
            ids.extend(rec.hands.iter().map(|h| h.track));
            empty += rec.hands.is_empty() as usize;
            if truth.is_some() {
                answers.push(metrics::Answer {
                    hands: rec.hands.iter().map(|h| (h.keypoints.clone(), h.hand.joints2d.clone())).collect(),
                    camera3d: rec.hands.iter().map(|h| h.hand.camera.as_ref().map(|c| c.joints3d.clone())).collect(),
                });
            }
            if outputs.glb {
                for h in &rec.hands {
                    let r = &h.hand;
                    let k = keys.entry(h.track).or_insert_with(|| TrackKeys { times: vec![], keys: vec![], faces: r.faces(&faces), seen: 0, stride: 1 });
                    k.push(time, r.camera.as_ref().map(|c| c.vertices.clone()).unwrap_or_else(|| r.vertices.clone()), outputs.glb_max_keys);
                }
            }
            let keep_img = if outputs.overlay { img } else { RgbImage::new(0, 0) };
            if tx.send((keep_img, rec)).is_err() {
                break;
            }
            n += 1;
            progress(n);
        }
        Ok(())
    })();
    drop(tx);
    let written = writer.join().map_err(|_| Error::Invalid("the writer thread failed".into()))?;
    // Dropping the uncommitted frames.jsonl (on any error below) removes it.
    result?;
    let (w, overlay, overlay_seconds) = written?;
    if n == 0 {
        return Err(Error::Invalid("the clip has no frames".into()));
    }
    w.commit()?;
    let seconds = t0.elapsed().as_secs_f64();
    let mut files = vec!["frames.jsonl".to_string()];
    if let Some(p) = overlay {
        files.push(p.strip_prefix(out).unwrap_or(&p).display().to_string());
    }
    let tracks = ids.len();
    for (id, k) in &keys {
        let m = keys_sampled(k, outputs.glb_max_keys, *id);
        let name = format!("hand_{id}.glb");
        m.write(&out.join(&name))?;
        files.push(name);
    }
    let scores = truth.map(|t| metrics::score(t, &answers));
    Ok(Summary {
        frames: n,
        tracks,
        hand_frames,
        frames_without_hands: empty,
        dropped,
        seconds,
        fps: n as f64 / seconds.max(1e-9),
        timing: tracker.timing,
        decode_wait,
        overlay_seconds,
        files,
        scores,
    })
}

/// A track's keys as an animation of at most `max` keys, evenly sampled (the last kept).
fn keys_sampled(k: &TrackKeys, max: usize, id: usize) -> AnimatedMesh {
    let n = k.keys.len();
    let pick: Vec<usize> = if n <= max { (0..n).collect() } else { (0..max).map(|i| (i * (n - 1)) / (max - 1)).collect() };
    AnimatedMesh { faces: k.faces.clone(), keys: pick.iter().map(|&i| k.keys[i].clone()).collect(), times: pick.iter().map(|&i| k.times[i]).collect(), name: format!("hand {id}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_track_keeps_a_bounded_even_sample_of_its_frames() {
        let mut k = TrackKeys { times: vec![], keys: vec![], faces: vec![], seen: 0, stride: 1 };
        for f in 0..1000 {
            k.push(f as f64, vec![[f as f64, 0.0, 1.0]], 10);
            assert!(k.keys.len() < 20, "frame {f}: {} keys", k.keys.len());
        }
        // Evenly spaced, times increasing, each key the frame of its time.
        let gaps: Vec<f64> = k.times.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.iter().all(|g| *g == gaps[0]), "{gaps:?}");
        assert!(k.keys.iter().zip(&k.times).all(|(v, t)| v[0][0] == *t));
        let m = keys_sampled(&k, 10, 1);
        assert!(m.keys.len() <= 10 && m.keys.len() >= 2);
        assert!(m.times.windows(2).all(|w| w[1] > w[0]));
    }
}
