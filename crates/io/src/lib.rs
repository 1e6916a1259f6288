//! # wildhand-io
//!
//! How wildhand reads and writes files, in one place:
//! - [`write_atomic`] and [`write_json`]: a file appears whole or not at all (a temporary
//!   file in the same folder, then a rename);
//! - [`StreamFile`]: the same for a file written line by line (labels, frames), which is
//!   removed unless committed;
//! - [`list_files`]: a folder's files of some extensions, in name order;
//! - with the `photo` feature (on by default): [`photo::load_photo`] and
//!   [`photo::decode_photo`] (the pixels turned upright by EXIF, the 35 mm focal length),
//!   PNG and JPEG encoding and writing.
#![deny(missing_docs)]

#[cfg(feature = "photo")]
pub mod photo;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors of this crate: each names the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system refused a read or write.
    #[error("{path}: {err}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        err: std::io::Error,
    },
    /// A file's content is not what was asked for (not a photo, a truncated JPEG).
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A value could not be written as JSON (a map with non-string keys).
    #[error("{path}: cannot write JSON ({err})")]
    Json {
        /// The file.
        path: PathBuf,
        /// What serde said.
        err: serde_json::Error,
    },
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: &Path, err: std::io::Error) -> Self {
        Error::Io { path: path.to_path_buf(), err }
    }
    /// An [`Error::Content`] for `path`.
    pub fn content(path: &Path, message: impl std::fmt::Display) -> Self {
        Error::Content { path: path.to_path_buf(), message: message.to_string() }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The folder a file goes in (`.` for a bare name).
fn parent(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// The hidden temporary file beside `path` that its bytes are written to first.
fn partial(path: &Path) -> Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| Error::content(path, "not a file path"))?;
    Ok(parent(path).join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id())))
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so
/// that readers never see a partial file. A folder that does not exist yet is created.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = parent(path);
    let tmp = partial(path)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Writes `value` as indented JSON and a final newline, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|err| Error::Json { path: path.to_path_buf(), err })?;
    write_atomic(path, (text + "\n").as_bytes())
}

/// A file written piece by piece that appears at its path only when [`StreamFile::commit`]
/// is called: until then the bytes go to a hidden temporary file beside it, which is
/// removed if the writer is dropped (an error on the way leaves no half-written file).
pub struct StreamFile {
    target: PathBuf,
    tmp: PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl StreamFile {
    /// Starts writing `target` (its folder created if missing).
    pub fn create(target: &Path) -> Result<StreamFile> {
        let dir = parent(target);
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let tmp = partial(target)?;
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(StreamFile { target: target.to_path_buf(), tmp, out: Some(std::io::BufWriter::new(f)) })
    }

    /// The path the file will have once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes one line (`line` and a newline).
    pub fn line(&mut self, line: &str) -> Result<()> {
        let out = self.out.as_mut().ok_or_else(|| Error::content(&self.target, "written after commit"))?;
        out.write_all(line.as_bytes()).and_then(|_| out.write_all(b"\n")).map_err(|e| Error::io(&self.target, e))
    }

    /// Flushes the bytes to disk and moves the file to its path.
    pub fn commit(mut self) -> Result<PathBuf> {
        let out = self.out.take().ok_or_else(|| Error::content(&self.target, "committed twice"))?;
        let f = out.into_inner().map_err(|e| Error::io(&self.target, e.into_error()))?;
        f.sync_all().map_err(|e| Error::io(&self.target, e))?;
        drop(f);
        std::fs::rename(&self.tmp, &self.target).map_err(|e| Error::io(&self.target, e))?;
        Ok(self.target.clone())
    }
}

impl Write for StreamFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.out.as_mut().ok_or_else(|| std::io::Error::other("written after commit"))?.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.as_mut().map_or(Ok(()), |o| o.flush())
    }
}

impl Drop for StreamFile {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The files in `dir` whose extension is one of `exts` (any case), sorted by name.
pub fn list_files(dir: &Path, exts: &[&str]) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::content(dir, format!("cannot list the folder ({e})")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e))))
        .collect();
    v.sort();
    Ok(v)
}

/// The photo extensions every reader of a folder of photos takes.
pub const PHOTO_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg"];
