//! Frames in and out: a clip decoded by the `ffmpeg` program (raw RGB through a pipe, on a
//! thread of its own so decoding overlaps the work), or a folder of PNG/JPEG frames; and
//! frames out to an H.264 mp4 through `ffmpeg`, or to PNG files when `ffmpeg` is not
//! installed.

use crate::{Error, Result};
use image::RgbImage;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// The `ffmpeg` program: `$WILDHAND_FFMPEG` or `ffmpeg` on the path.
pub fn ffmpeg() -> String {
    std::env::var("WILDHAND_FFMPEG").unwrap_or_else(|_| "ffmpeg".into())
}

/// The `ffprobe` program: `$WILDHAND_FFPROBE` or `ffprobe` on the path.
pub fn ffprobe() -> String {
    std::env::var("WILDHAND_FFPROBE").unwrap_or_else(|_| "ffprobe".into())
}

/// Whether `ffmpeg` runs.
pub fn have_ffmpeg() -> bool {
    Command::new(ffmpeg()).arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// A clip's size and rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// Width (pixels).
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// The frame count, when the container says it.
    pub frames: Option<usize>,
}

/// The largest frame side read (pixels): a guard against a header that claims a huge frame.
pub const MAX_SIDE: u32 = 16384;

/// Frames as they are decoded.
pub struct Frames {
    /// The clip's size and rate.
    pub info: Info,
    rx: Receiver<Result<RgbImage>>,
    worker: Option<std::thread::JoinHandle<()>>,
}

impl Frames {
    /// Opens a clip (any container `ffmpeg` reads) or a folder of PNG/JPEG frames (in name
    /// order, at `fps`, default 30); the error names the path.
    pub fn open(path: &Path, fps: Option<f64>) -> Result<Frames> {
        if path.is_dir() {
            return Frames::folder(path, fps.unwrap_or(30.0));
        }
        if !path.is_file() {
            return Err(Error::Invalid(format!("{}: no such clip or folder of frames", path.display())));
        }
        let info = probe(path)?;
        let info = Info { fps: fps.unwrap_or(info.fps), ..info };
        let mut child = Command::new(ffmpeg())
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-an", "-sn", "-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::Invalid(format!("{}: cannot run {} ({e}); install ffmpeg (Debian: apt-get install ffmpeg) or pass a folder of frames", path.display(), ffmpeg())))?;
        let mut out = child.stdout.take().ok_or_else(|| Error::Invalid("ffmpeg: no output pipe".into()))?;
        let (tx, rx) = sync_channel(4);
        let name = path.display().to_string();
        let worker = std::thread::spawn(move || {
            let n = info.width as usize * info.height as usize * 3;
            loop {
                let mut buf = vec![0u8; n];
                match read_full(&mut out, &mut buf) {
                    Ok(0) => break,
                    Ok(k) if k < n => {
                        let _ = tx.send(Err(Error::Invalid(format!("{name}: the decoder stopped inside a frame ({k} of {n} bytes)"))));
                        break;
                    }
                    Ok(_) => {
                        let img = RgbImage::from_raw(info.width, info.height, buf).expect("the buffer has the frame's size");
                        if tx.send(Ok(img)).is_err() {
                            break;
                        }
                    }
                    Err(e) => {
                        let _ = tx.send(Err(Error::Invalid(format!("{name}: {e}"))));
                        break;
                    }
                }
            }
            drop(out);
            let status = child.wait();
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            if !status.is_ok_and(|s| s.success()) {
                let line = err.lines().find(|l| !l.trim().is_empty()).unwrap_or("ffmpeg failed").to_string();
                let _ = tx.send(Err(Error::Invalid(format!("{name}: {line}"))));
            }
        });
        Ok(Frames { info, rx, worker: Some(worker) })
    }

    fn folder(dir: &Path, fps: f64) -> Result<Frames> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| Error::Invalid(format!("{}: {e}", dir.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")))
            .collect();
        files.sort();
        let first = files.first().ok_or_else(|| Error::Invalid(format!("{}: no PNG or JPEG frames in the folder", dir.display())))?;
        let (width, height) = image::image_dimensions(first).map_err(|e| Error::Invalid(format!("{}: {e}", first.display())))?;
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(Error::Invalid(format!("{}: {width}x{height} is larger than {MAX_SIDE} pixels a side", first.display())));
        }
        let info = Info { width, height, fps, frames: Some(files.len()) };
        let (tx, rx): (SyncSender<Result<RgbImage>>, _) = sync_channel(4);
        let worker = std::thread::spawn(move || {
            for f in files {
                let img = image::open(&f).map(|i| i.to_rgb8()).map_err(|e| Error::Invalid(format!("{}: {e}", f.display())));
                let img = img.and_then(|i| {
                    if i.dimensions() == (width, height) { Ok(i) } else { Err(Error::Invalid(format!("{}: {}x{}, the first frame is {width}x{height}", f.display(), i.width(), i.height()))) }
                });
                let stop = img.is_err();
                if tx.send(img).is_err() || stop {
                    break;
                }
            }
        });
        Ok(Frames { info, rx, worker: Some(worker) })
    }

    /// The next frame, `None` at the end.
    pub fn next_frame(&mut self) -> Option<Result<RgbImage>> {
        self.rx.recv().ok()
    }
}

impl Drop for Frames {
    fn drop(&mut self) {
        // Unblock the worker (its sends fail once the receiver is gone), then wait for it.
        let (_, dead) = sync_channel(1);
        self.rx = dead;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut k = 0;
    while k < buf.len() {
        match r.read(&mut buf[k..]) {
            Ok(0) => break,
            Ok(n) => k += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(k)
}

/// A clip's size and rate from `ffprobe`.
pub fn probe(path: &Path) -> Result<Info> {
    let out = Command::new(ffprobe())
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries", "stream=width,height,avg_frame_rate,r_frame_rate,nb_frames", "-of", "json"])
        .arg(path)
        .output()
        .map_err(|e| Error::Invalid(format!("{}: cannot run {} ({e}); install ffmpeg (Debian: apt-get install ffmpeg) or pass a folder of frames", path.display(), ffprobe())))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(Error::Invalid(format!("{}: {}", path.display(), err.lines().next().unwrap_or("not a clip ffprobe reads"))));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| Error::Invalid(format!("{}: ffprobe: {e}", path.display())))?;
    let s = v["streams"].get(0).ok_or_else(|| Error::Invalid(format!("{}: no video stream", path.display())))?;
    let dim = |k: &str| s[k].as_u64().filter(|&d| d > 0 && d <= MAX_SIDE as u64).map(|d| d as u32);
    let (width, height) = match (dim("width"), dim("height")) {
        (Some(w), Some(h)) => (w, h),
        _ => return Err(Error::Invalid(format!("{}: the video stream's size is missing or over {MAX_SIDE} pixels", path.display()))),
    };
    let rate = |k: &str| {
        let r = s[k].as_str()?;
        let (a, b) = r.split_once('/')?;
        let (a, b): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
        Some(a / b).filter(|f| f.is_finite() && *f > 0.0 && *f <= 1000.0)
    };
    let fps = rate("avg_frame_rate").or_else(|| rate("r_frame_rate")).unwrap_or(30.0);
    let frames = s["nb_frames"].as_str().and_then(|n| n.parse().ok());
    Ok(Info { width, height, fps, frames })
}

/// Frames written out: an mp4 through `ffmpeg`, or numbered PNGs.
pub struct Sink {
    kind: SinkKind,
    target: PathBuf,
    count: usize,
}

enum SinkKind {
    Mp4 { child: Child, stdin: Option<ChildStdin>, tmp: PathBuf, size: (u32, u32) },
    Png { dir: PathBuf },
}

impl Sink {
    /// An mp4 at `path` (H.264 when `ffmpeg` has libx264, MPEG-4 part 2 otherwise) at `fps`
    /// for frames of `width x height`, or PNG frames in the folder `path` without its
    /// extension when `ffmpeg` is not installed. The mp4 appears only when [`Sink::finish`]
    /// succeeds.
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<Sink> {
        if !have_ffmpeg() {
            let dir = path.with_extension("");
            std::fs::create_dir_all(&dir).map_err(|e| Error::Invalid(format!("{}: {e}", dir.display())))?;
            return Ok(Sink { kind: SinkKind::Png { dir: dir.clone() }, target: dir, count: 0 });
        }
        let codec = if encoders().contains("libx264") { "libx264" } else { "mpeg4" };
        let tmp = path.with_file_name(format!(".{}.tmp{}.mp4", path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), std::process::id()));
        if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(|e| Error::Invalid(format!("{}: {e}", d.display())))?;
        }
        let mut cmd = Command::new(ffmpeg());
        cmd.args(["-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &format!("{width}x{height}"), "-r", &format!("{fps}"), "-i", "pipe:0"]);
        // yuv420p (which every player takes) needs even sides.
        cmd.args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", codec, "-pix_fmt", "yuv420p"]);
        if codec == "libx264" {
            cmd.args(["-preset", "veryfast", "-crf", "18"]);
        } else {
            cmd.args(["-q:v", "3"]);
        }
        let mut child =
            cmd.arg(&tmp).stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().map_err(|e| Error::Invalid(format!("{}: cannot run {} ({e})", path.display(), ffmpeg())))?;
        let stdin = child.stdin.take();
        Ok(Sink { kind: SinkKind::Mp4 { child, stdin, tmp, size: (width, height) }, target: path.to_path_buf(), count: 0 })
    }

    /// Writes the next frame.
    pub fn push(&mut self, img: &RgbImage) -> Result<()> {
        match &mut self.kind {
            SinkKind::Png { dir } => {
                let p = dir.join(format!("{:06}.png", self.count));
                wildhand_io::photo::save_png(img, &p)?;
            }
            SinkKind::Mp4 { stdin, size, .. } => {
                if img.dimensions() != *size {
                    return Err(Error::Invalid(format!("{}: a {}x{} frame in a {}x{} clip", self.target.display(), img.width(), img.height(), size.0, size.1)));
                }
                let s = stdin.as_mut().ok_or_else(|| Error::Invalid("the encoder is closed".into()))?;
                s.write_all(img.as_raw()).map_err(|e| Error::Invalid(format!("{}: the encoder stopped ({e})", self.target.display())))?;
            }
        }
        self.count += 1;
        Ok(())
    }

    /// Closes the output; the path written (the mp4, or the PNG folder).
    pub fn finish(mut self) -> Result<PathBuf> {
        if let SinkKind::Mp4 { child, stdin, tmp, .. } = &mut self.kind {
            drop(stdin.take());
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            let ok = child.wait().is_ok_and(|s| s.success());
            if !ok || self.count == 0 {
                let _ = std::fs::remove_file(&*tmp);
                return Err(Error::Invalid(format!("{}: {}", self.target.display(), if self.count == 0 { "no frames" } else { err.lines().next().unwrap_or("ffmpeg failed") })));
            }
            std::fs::rename(&*tmp, &self.target).map_err(|e| Error::Invalid(format!("{}: {e}", self.target.display())))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for SinkKind {
    fn drop(&mut self) {
        if let SinkKind::Mp4 { child, stdin, tmp, .. } = self {
            // A sink dropped before `finish` (an error on the way) leaves no clip behind.
            if stdin.take().is_some() {
                let _ = child.kill();
                let _ = child.wait();
                let _ = std::fs::remove_file(&*tmp);
            }
        }
    }
}

/// `ffmpeg -encoders`' text ("" when it does not run).
fn encoders() -> String {
    Command::new(ffmpeg()).args(["-hide_banner", "-encoders"]).stderr(Stdio::null()).output().map(|o| String::from_utf8_lossy(&o.stdout).into_owned()).unwrap_or_default()
}
