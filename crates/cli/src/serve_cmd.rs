//! `wildhand serve` (the HTTP server) and `wildhand bench serve` (its load bench): thin
//! drivers over [`wildhand_serve`].

use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::time::Duration;
use wildhand_serve::Limits;

/// The server's limits, as flags.
#[derive(Args, Clone, Debug)]
pub struct LimitArgs {
    /// Photos solved at once (default: the cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Requests that may wait for a worker; beyond, 503 with Retry-After (default: 4 per worker).
    #[arg(long)]
    queue: Option<usize>,
    /// The largest body, MiB (413 beyond).
    #[arg(long, default_value_t = 32)]
    body_limit_mb: usize,
    /// The most a request may take, seconds (504 beyond).
    #[arg(long, default_value_t = 60.0)]
    timeout: f64,
    /// The most a client may take to send its headers, and its body, seconds.
    #[arg(long, default_value_t = 10.0)]
    read_timeout: f64,
    /// Connections held open at once.
    #[arg(long, default_value_t = 256)]
    max_connections: usize,
}

impl LimitArgs {
    fn limits(&self) -> Result<Limits> {
        let d = self.workers.map_or_else(Limits::default, Limits::with_workers);
        let secs = |flag: &str, s: f64| -> Result<Duration> {
            if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
                bail!("--{flag} must be a positive number of seconds up to a day, not {s}");
            }
            Ok(Duration::from_secs_f64(s))
        };
        let l = Limits {
            workers: d.workers,
            queue: self.queue.unwrap_or(d.queue),
            body_bytes: self.body_limit_mb.checked_mul(1 << 20).context("--body-limit-mb is too large")?,
            request_timeout: secs("timeout", self.timeout)?,
            read_timeout: secs("read-timeout", self.read_timeout)?,
            max_connections: self.max_connections,
        };
        l.check().map_err(|e| anyhow::anyhow!("--{}", e.to_string().replace('_', "-")))?;
        Ok(l)
    }
}

/// `wildhand serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// The address to listen on (port 0: any free port, printed).
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: String,
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand serve`: listens, loads the models, serves until SIGTERM or Ctrl-C, drains.
pub fn serve(a: ServeArgs) -> Result<()> {
    let limits = a.limits.limits()?;
    let models = a.detector.dir.clone().unwrap_or_else(wildhand_detect::models::default_dir);
    let quiet = a.report.quiet || a.report.json;
    let summary = wildhand_serve::run(
        &a.addr,
        limits,
        &models,
        a.detector.lite,
        |addr| {
            if !quiet {
                eprintln!("serve: listening on http://{addr} (loading the models)");
            }
        },
        || {
            if !quiet {
                eprintln!("serve: ready: POST /v1/reconstruct, GET /healthz, /readyz, /metrics");
            }
        },
    )?;
    if a.report.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else if !a.report.quiet {
        let counts: Vec<String> = summary.by_status.iter().map(|(s, n)| format!("{s}: {n}")).collect();
        let total: u64 = summary.by_status.values().sum();
        println!("serve: {total} requests ({}) in {:.1} s on {}; drained and stopped", if counts.is_empty() { "none".into() } else { counts.join(", ") }, summary.seconds, summary.addr);
    }
    Ok(())
}

/// `wildhand bench serve`.
#[derive(Args)]
pub struct BenchServeArgs {
    /// The photo to post (JPEG or PNG with a hand).
    #[arg(long)]
    photo: PathBuf,
    /// Copies the photo function runs alone, for the baseline.
    #[arg(long, default_value_t = 24)]
    photos: usize,
    /// Requests per client in each load.
    #[arg(long, default_value_t = 3)]
    per_client: usize,
    /// Write the report here (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand bench serve`.
pub fn bench_serve(a: BenchServeArgs) -> Result<()> {
    if !(1..=10_000).contains(&a.photos) || !(1..=1000).contains(&a.per_client) {
        bail!("--photos must be 1 to 10000 and --per-client 1 to 1000");
    }
    let limits = a.limits.limits()?;
    let photo = std::fs::read(&a.photo).with_context(|| format!("{}: cannot read", a.photo.display()))?;
    let models = a.detector.dir.clone().unwrap_or_else(wildhand_detect::models::default_dir);
    let quiet = a.report.quiet || a.report.json;
    let r = wildhand_serve::bench::run(&photo, limits, &models, a.detector.lite, a.photos, a.per_client, &|m| {
        if !quiet {
            eprintln!("bench serve: {m}");
        }
    })?;
    if !a.report.finish(a.out.as_deref(), &r)? {
        return Ok(());
    }
    println!("the photo function alone: {:.2} photos/s ({} copies in parallel)", r.direct_photos_per_second, r.photos);
    println!("| load | clients | requests | 200 | 503 | other | photos/s | vs alone | p50 ms | p99 ms | wrong |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for row in &r.loads {
        let l = &row.report;
        let (ok, busy) = (l.by_status.get(&200).copied().unwrap_or(0), l.by_status.get(&503).copied().unwrap_or(0));
        println!(
            "| {}x | {} | {} | {ok} | {busy} | {} | {:.2} | {:.2} | {:.0} | {:.0} | {} |",
            row.factor,
            l.clients,
            l.requests,
            l.requests - ok - busy,
            l.throughput,
            row.ratio,
            l.p50_ms,
            l.p99_ms,
            l.wrong
        );
    }
    for f in &r.faults {
        println!("bad client: {}: {} ({})", f.what, if f.status == 0 { "dropped".to_string() } else { f.status.to_string() }, if f.refused { "refused" } else { "NOT refused" });
    }
    println!("answers after the bad clients: {}", if r.answers_after_faults { "yes, the same" } else { "NO" });
    if let (Some(l), Some(p)) = (r.rss_loaded_mib, r.rss_peak_mib) {
        println!("memory: {l:.0} MiB with the models loaded, {p:.0} MiB at the peak (the limits bound the bodies held to (workers + queue) x the body limit)");
    }
    Ok(())
}
