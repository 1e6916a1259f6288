//! The server's load bench: throughput and latency at 1x, 2x and 4x its capacity beside
//! the photo function run over the same photos as `reconstruct DIR` runs them, then the
//! bad clients; all on the loopback address, in one process.

use crate::load::{Fault, LoadReport, faults, load, request};
use crate::{Error, Limits, Result, Server};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// What the bench measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    /// The server's limits (capacity: workers + queue).
    pub limits: Limits,
    /// Photos per second of the photo function over `photos` copies in parallel, as
    /// `wildhand reconstruct DIR` runs a folder (the same machine, the same run).
    pub direct_photos_per_second: f64,
    /// The copies it ran.
    pub photos: usize,
    /// One row per load: clients at 1x, 2x and 4x the capacity.
    pub loads: Vec<LoadRow>,
    /// The bad clients, and whether each was refused.
    pub faults: Vec<Fault>,
    /// Whether the server answered a good request after them, with the first answer.
    pub answers_after_faults: bool,
    /// The process's resident memory after the models loaded, MiB (Linux; else none).
    pub rss_loaded_mib: Option<f64>,
    /// Its peak over the whole bench, overloads included, MiB.
    pub rss_peak_mib: Option<f64>,
}

/// A line of `/proc/self/status` (`VmRSS`, `VmHWM`) in MiB.
fn status_mib(key: &str) -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = s.lines().find(|l| l.starts_with(key))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// One load's figures and their ratio to the photo function's own throughput.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LoadRow {
    /// Clients over the capacity.
    pub factor: usize,
    /// The figures.
    pub report: LoadReport,
    /// Its throughput over [`BenchReport::direct_photos_per_second`].
    pub ratio: f64,
}

/// Runs the bench on `photo` (a JPEG or PNG with a hand): `per_client` requests per
/// client, and `photos` copies for the direct baseline.
pub fn run(photo: &[u8], limits: Limits, models: &std::path::Path, lite: bool, photos: usize, per_client: usize, progress: &dyn Fn(&str)) -> Result<BenchReport> {
    let server = Server::new(limits.clone())?;
    progress("loading the models");
    server.load(models, lite)?;
    let rss_loaded_mib = status_mib("VmRSS:");
    let m = server.shared.models.get().ok_or_else(|| Error::Invalid("the models did not load".into()))?;
    // The baseline: the photo function over copies, in parallel, as a folder is run.
    progress("the photo function alone");
    let options = wildhand_pipeline::photo::PhotoOptions::default();
    let solve = || -> Result<()> {
        let p = wildhand_io::photo::decode_photo(photo, std::path::Path::new("photo")).map_err(wildhand_pipeline::Error::from)?;
        wildhand_pipeline::photo::scene(&m.stages, &m.detector, &options, &p.image, p.focal_35mm, "photo".into())?;
        Ok(())
    };
    solve()?;
    let t0 = Instant::now();
    (0..photos).into_par_iter().map(|_| solve()).collect::<Result<Vec<()>>>()?;
    let direct = photos as f64 / t0.elapsed().as_secs_f64().max(1e-9);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().map_err(Error::Runtime)?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let listener = rt.block_on(tokio::net::TcpListener::bind("127.0.0.1:0")).map_err(|err| Error::Bind { addr: "127.0.0.1:0".into(), err })?;
    let addr = listener.local_addr().map_err(|err| Error::Bind { addr: "127.0.0.1:0".into(), err })?;
    let s = server.clone();
    let serving = rt.spawn(async move {
        s.serve(listener, async {
            let _ = rx.await;
        })
        .await
    });
    let timeout = limits.request_timeout + Duration::from_secs(10);
    let first = request(addr, "POST", "/v1/reconstruct", photo, timeout).map_err(|e| Error::Invalid(format!("the first request: {e}")))?;
    if first.status != 200 {
        return Err(Error::Invalid(format!("the first request got {}: {}", first.status, String::from_utf8_lossy(&first.body))));
    }
    let capacity = limits.workers + limits.queue;
    let mut loads = vec![];
    for factor in [1, 2, 4] {
        progress(&format!("{factor}x the capacity: {} clients", factor * capacity));
        let report = load(addr, "/v1/reconstruct", photo, factor * capacity, per_client, Some(&first.body), timeout);
        loads.push(LoadRow { factor, ratio: report.throughput / direct, report });
    }
    progress("bad clients");
    // Each bad byte a twentieth of the read timeout apart: the drips outlast it.
    let faults = faults(addr, photo, limits.body_bytes, limits.read_timeout / 20, 64, timeout);
    let after = request(addr, "POST", "/v1/reconstruct", photo, timeout).is_ok_and(|a| a.status == 200 && a.body == first.body);
    let _ = tx.send(());
    let _ = rt.block_on(serving);
    Ok(BenchReport { limits, direct_photos_per_second: direct, photos, loads, faults, answers_after_faults: after, rss_loaded_mib, rss_peak_mib: status_mib("VmHWM:") })
}
