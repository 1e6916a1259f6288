//! # wildhand-serve
//!
//! The HTTP server: the pipeline's photo function ([`wildhand_pipeline::photo::scene`])
//! behind a bounded queue.
//!
//! - `POST /v1/reconstruct`: the body is a JPEG or PNG; the query takes `reconstruct`'s
//!   options (`max_hands`, `solver`, `focal`, `principal=CX,CY`, `tiles`) and `glb=1`
//!   (each hand's GLB, base64, in `glb`), `name` (the photo's name in the answer). The
//!   answer is the scene `hands.json` holds, the same numbers to the bit.
//! - `GET /healthz` (the process is up), `GET /readyz` (the models are loaded),
//!   `GET /metrics` (Prometheus text: requests by status, latency, queue depth, hands).
//!
//! Limits ([`Limits`]): the models are loaded once; photos are solved on `workers` blocking
//! threads; at most `queue` more requests wait, and any beyond get `503` with
//! `Retry-After`. A body over `body_bytes` gets `413`; headers or a body that do not
//! arrive within `read_timeout` get the connection closed or `408`; a request that takes
//! longer than `request_timeout` gets `504`. A bad image gets `400` with the message the
//! command line gives. The server stops taking connections on the shutdown signal and
//! answers those in flight before it returns.
#![deny(missing_docs)]

pub mod bench;
pub mod load;
mod metrics;

use axum::Router;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use base64::Engine;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;
use wildhand_detect::Detector;
use wildhand_pipeline::photo::PhotoOptions;
use wildhand_pipeline::reconstruct::{Solver, Stages};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The address cannot be listened on.
    #[error("{addr}: cannot listen ({err})")]
    Bind {
        /// The address.
        addr: String,
        /// What the system said.
        err: std::io::Error,
    },
    /// A setting out of range (the message names it).
    #[error("{0}")]
    Invalid(String),
    /// The async runtime could not start.
    #[error("the server's runtime: {0}")]
    Runtime(std::io::Error),
    /// From the pipeline (the models).
    #[error(transparent)]
    Pipeline(#[from] wildhand_pipeline::Error),
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// How much the server takes on.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Limits {
    /// Photos solved at once (blocking threads; default: the cores).
    pub workers: usize,
    /// Requests that may wait for a worker; beyond, `503`.
    pub queue: usize,
    /// The largest body, bytes (`413` beyond).
    pub body_bytes: usize,
    /// The most a request may take from its headers to its answer (`504` beyond).
    pub request_timeout: Duration,
    /// The most a client may take to send its headers, and its body (slow clients are cut).
    pub read_timeout: Duration,
    /// Connections held open at once; more wait in the system's backlog.
    pub max_connections: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits::with_workers(std::thread::available_parallelism().map_or(2, |n| n.get()))
    }
}

impl Limits {
    /// The default limits for `workers` workers: a queue of 4 per worker.
    pub fn with_workers(workers: usize) -> Limits {
        Limits { workers, queue: 4 * workers, body_bytes: 32 << 20, request_timeout: Duration::from_secs(60), read_timeout: Duration::from_secs(10), max_connections: 256 }
    }

    /// Checks each limit; the error names it.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Invalid(m));
        if !(1..=1024).contains(&self.workers) {
            return bad(format!("workers must be 1 to 1024, not {}", self.workers));
        }
        if self.queue > 1 << 20 {
            return bad(format!("queue must be at most 1048576, not {}", self.queue));
        }
        if !(1..=(1 << 30)).contains(&self.body_bytes) {
            return bad(format!("body_bytes must be 1 to 1 GiB, not {}", self.body_bytes));
        }
        if self.request_timeout.is_zero() || self.read_timeout.is_zero() {
            return bad("timeouts must be positive".into());
        }
        if self.max_connections == 0 {
            return bad("max_connections must be at least 1".into());
        }
        Ok(())
    }
}

/// The models, once loaded.
struct Models {
    stages: Stages<'static>,
    detector: Detector,
}

/// What every request shares.
struct Shared {
    models: OnceLock<Models>,
    limits: Limits,
    /// Permits to be admitted (workers + queue).
    admit: Arc<Semaphore>,
    /// Permits to solve.
    work: Arc<Semaphore>,
    /// Requests admitted and not yet solving.
    waiting: AtomicUsize,
    metrics: metrics::Metrics,
    draining: AtomicBool,
}

/// A server's state: built unloaded ([`Server::new`]), its models loaded once
/// ([`Server::load`]); it answers `/healthz` at once and `/readyz` once loaded.
#[derive(Clone)]
pub struct Server {
    shared: Arc<Shared>,
}

/// What a run of the server did, when it stopped.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    /// The address it listened on.
    pub addr: String,
    /// Requests answered, by status.
    pub by_status: std::collections::BTreeMap<u16, u64>,
    /// Seconds it ran.
    pub seconds: f64,
}

impl Server {
    /// A server with these limits and no models yet.
    pub fn new(limits: Limits) -> Result<Server> {
        limits.check()?;
        let shared = Shared {
            models: OnceLock::new(),
            admit: Arc::new(Semaphore::new(limits.workers + limits.queue)),
            work: Arc::new(Semaphore::new(limits.workers)),
            waiting: AtomicUsize::new(0),
            metrics: metrics::Metrics::new(),
            draining: AtomicBool::new(false),
            limits,
        };
        Ok(Server { shared: Arc::new(shared) })
    }

    /// Loads the shipped stages and the detector from `models` (the lite landmark model
    /// with `lite`); from then on the server is ready.
    pub fn load(&self, models: &std::path::Path, lite: bool) -> Result<()> {
        let (stages, detector) = wildhand_pipeline::photo::open_stages(wildhand_pipeline::reconstruct::builtin_right()?, Solver::NetFit, wildhand_pipeline::reconstruct::DEFAULT_INPUTS, models, lite)?;
        self.with_models(stages, detector);
        Ok(())
    }

    /// Takes stages and a detector already open (the stages must hold the network and
    /// the fit: shipped with [`Solver::NetFit`]).
    pub fn with_models(&self, stages: Stages<'static>, detector: Detector) {
        let _ = self.shared.models.set(Models { stages, detector });
    }

    /// Whether the models are loaded.
    pub fn ready(&self) -> bool {
        self.shared.models.get().is_some()
    }

    /// The routes.
    pub fn router(&self) -> Router {
        Router::new()
            .route("/v1/reconstruct", post(reconstruct))
            .route("/healthz", get(|| async { "ok\n" }))
            .route("/readyz", get(readyz))
            .route("/metrics", get(metrics_text))
            .fallback(|| async { error(StatusCode::NOT_FOUND, "no such endpoint: POST /v1/reconstruct, GET /healthz, /readyz or /metrics") })
            .with_state(self.clone())
    }

    /// Serves `listener` until `shutdown` resolves, then stops taking connections and
    /// answers the requests in flight (waiting at most the request timeout and 5 s more).
    pub async fn serve(&self, listener: tokio::net::TcpListener, shutdown: impl std::future::Future<Output = ()>) -> Result<Summary> {
        use hyper_util::rt::{TokioIo, TokioTimer};
        let t0 = Instant::now();
        let addr = listener.local_addr().map(|a| a.to_string()).unwrap_or_default();
        let router = self.router();
        let graceful = hyper_util::server::graceful::GracefulShutdown::new();
        let conns = Arc::new(Semaphore::new(self.shared.limits.max_connections));
        let read_timeout = self.shared.limits.read_timeout;
        tokio::pin!(shutdown);
        loop {
            // At most max_connections at once: the next waits in the backlog.
            let permit = tokio::select! {
                p = conns.clone().acquire_owned() => match p { Ok(p) => p, Err(_) => break },
                _ = &mut shutdown => break,
            };
            let (stream, _) = tokio::select! {
                r = listener.accept() => match r {
                    Ok(s) => s,
                    // A refused accept (too many files open) is retried after a pause.
                    Err(_) => { tokio::time::sleep(Duration::from_millis(50)).await; continue; }
                },
                _ = &mut shutdown => break,
            };
            let _ = stream.set_nodelay(true);
            let service = hyper_util::service::TowerToHyperService::new(router.clone());
            let mut http = hyper::server::conn::http1::Builder::new();
            http.timer(TokioTimer::new()).header_read_timeout(read_timeout).keep_alive(true);
            let conn = graceful.watch(http.serve_connection(TokioIo::new(stream), service));
            tokio::spawn(async move {
                let _ = conn.await;
                drop(permit);
            });
        }
        self.shared.draining.store(true, Ordering::SeqCst);
        drop(listener);
        let grace = self.shared.limits.request_timeout + Duration::from_secs(5);
        let _ = tokio::time::timeout(grace, graceful.shutdown()).await;
        Ok(Summary { addr, by_status: self.shared.metrics.by_status(), seconds: t0.elapsed().as_secs_f64() })
    }
}

/// Runs a server on `addr` in a runtime of its own: binds, calls `listening` with the
/// address bound, loads the models (`/readyz` answers 503 until then), calls `ready`, and
/// serves until SIGTERM or SIGINT, then drains.
pub fn run(addr: &str, limits: Limits, models: &std::path::Path, lite: bool, listening: impl FnOnce(SocketAddr), ready: impl FnOnce()) -> Result<Summary> {
    let server = Server::new(limits)?;
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().map_err(Error::Runtime)?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(addr).await.map_err(|err| Error::Bind { addr: addr.to_string(), err })?;
        listening(listener.local_addr().map_err(|err| Error::Bind { addr: addr.to_string(), err })?);
        let s = server.clone();
        let serving = tokio::spawn(async move { s.serve(listener, shutdown_signal()).await });
        let (s, dir) = (server.clone(), models.to_path_buf());
        tokio::task::spawn_blocking(move || s.load(&dir, lite)).await.map_err(|_| Error::Invalid("the model loader stopped".into()))??;
        ready();
        serving.await.map_err(|_| Error::Invalid("the server stopped".into()))?
    })
}

/// SIGTERM or SIGINT (Ctrl-C).
async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {},
                    _ = tokio::signal::ctrl_c() => {},
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// A one-line error answer: `{"error": message}` with `status`.
fn error(status: StatusCode, message: impl std::fmt::Display) -> Response {
    let body = serde_json::json!({ "error": message.to_string() }).to_string() + "\n";
    (status, [(header::CONTENT_TYPE, "application/json")], body).into_response()
}

async fn readyz(State(s): State<Server>) -> Response {
    if s.shared.draining.load(Ordering::SeqCst) {
        error(StatusCode::SERVICE_UNAVAILABLE, "draining")
    } else if s.ready() {
        (StatusCode::OK, "ready\n").into_response()
    } else {
        error(StatusCode::SERVICE_UNAVAILABLE, "the models are loading")
    }
}

async fn metrics_text(State(s): State<Server>) -> Response {
    let sh = &s.shared;
    let running = sh.limits.workers - sh.work.available_permits();
    let text = sh.metrics.encode(sh.waiting.load(Ordering::SeqCst), running);
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response()
}

/// A request's options from its query; the error names the parameter.
fn options(query: Option<&str>) -> std::result::Result<(PhotoOptions, bool, String), String> {
    let mut o = PhotoOptions::default();
    let (mut glb, mut name) = (false, "request".to_string());
    for pair in query.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let v = v.replace('+', " ");
        let num = |what: &str| v.parse::<f64>().map_err(|_| format!("{what}: {v:?} is not a number"));
        match k {
            "max_hands" => o.max_hands = v.parse().map_err(|_| format!("max_hands: {v:?} is not a whole number"))?,
            "tiles" => o.tiles = v.parse().map_err(|_| format!("tiles: {v:?} is not a whole number"))?,
            "solver" => o.solver = serde_json::from_value(serde_json::Value::String(v.clone())).map_err(|_| format!("solver: {v:?} is not net-fit, net or fit"))?,
            "focal" => o.focal = Some(num("focal")?),
            "principal" => {
                let p: Vec<f64> = v.split(',').map(|x| x.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| format!("principal: {v:?} is not CX,CY"))?;
                o.principal = Some(<[f64; 2]>::try_from(p).map_err(|_| format!("principal: {v:?} is not CX,CY"))?);
            }
            "glb" => glb = matches!(v.as_str(), "1" | "true" | "yes"),
            "name" if !v.is_empty() && v.len() <= 256 && !v.contains(['/', '\\']) => name = v,
            "name" => return Err(format!("name: {v:?} must be 1 to 256 characters with no slash")),
            other => return Err(format!("unknown parameter {other:?} (max_hands, solver, focal, principal, tiles, glb, name)")),
        }
    }
    o.check().map_err(|e| e.to_string())?;
    Ok((o, glb, name))
}

async fn reconstruct(State(s): State<Server>, req: Request) -> Response {
    let t0 = Instant::now();
    let sh = s.shared.clone();
    let r = answer(&s, req).await;
    let status = r.status().as_u16();
    sh.metrics.observe(status, t0.elapsed().as_secs_f64());
    r
}

async fn answer(s: &Server, req: Request) -> Response {
    let sh = &s.shared;
    if sh.models.get().is_none() {
        return with_retry(error(StatusCode::SERVICE_UNAVAILABLE, "the models are loading"));
    }
    let (options, glb, name) = match options(req.uri().query()) {
        Ok(v) => v,
        Err(m) => return error(StatusCode::BAD_REQUEST, m),
    };
    // Admission: a full queue answers at once.
    let Ok(admitted) = sh.admit.clone().try_acquire_owned() else {
        return with_retry(error(StatusCode::SERVICE_UNAVAILABLE, "the queue is full; retry later"));
    };
    let limit = sh.limits.body_bytes;
    if let Some(n) = req.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()).and_then(|v| v.parse::<u64>().ok())
        && n > limit as u64
    {
        return error(StatusCode::PAYLOAD_TOO_LARGE, format!("the body is {n} bytes; at most {limit} are taken"));
    }
    let deadline = tokio::time::Instant::now() + sh.limits.request_timeout;
    let read = tokio::time::timeout(sh.limits.read_timeout, http_body_util::BodyExt::collect(http_body_util::Limited::new(req.into_body(), limit)));
    let bytes = match read.await {
        Err(_) => return error(StatusCode::REQUEST_TIMEOUT, format!("the body did not arrive within {} s", sh.limits.read_timeout.as_secs_f64())),
        Ok(Err(e)) if e.downcast_ref::<http_body_util::LengthLimitError>().is_some() => return error(StatusCode::PAYLOAD_TOO_LARGE, format!("the body exceeds {limit} bytes")),
        Ok(Err(e)) => return error(StatusCode::BAD_REQUEST, format!("the body could not be read: {e}")),
        Ok(Ok(b)) => b.to_bytes(),
    };
    if bytes.is_empty() {
        return error(StatusCode::BAD_REQUEST, "the request has no body: send a JPEG or PNG photo");
    }
    sh.waiting.fetch_add(1, Ordering::SeqCst);
    let work = tokio::time::timeout_at(deadline, sh.work.clone().acquire_owned()).await;
    sh.waiting.fetch_sub(1, Ordering::SeqCst);
    let Ok(Ok(work)) = work else {
        return error(StatusCode::GATEWAY_TIMEOUT, "no worker was free within the request timeout");
    };
    // The permits go with the blocking work: a client that leaves does not free a worker
    // that is still solving its photo.
    let shared = sh.clone();
    let job = tokio::task::spawn_blocking(move || {
        let _permits = (admitted, work);
        let m = shared.models.get().ok_or_else(|| (StatusCode::SERVICE_UNAVAILABLE, "the models are loading".to_string()))?;
        let photo = wildhand_io::photo::decode_photo(&bytes, std::path::Path::new(&name)).map_err(|e| (StatusCode::BAD_REQUEST, e.to_string()))?;
        let scene = wildhand_pipeline::photo::scene(&m.stages, &m.detector, &options, &photo.image, photo.focal_35mm, name).map_err(|e| (StatusCode::UNPROCESSABLE_ENTITY, e.to_string()))?;
        shared.metrics.hands(scene.hands.len());
        let faces = m.stages.model.faces();
        let glb = glb.then(|| scene.hands.iter().map(|h| base64::engine::general_purpose::STANDARD.encode(h.camera_mesh(faces).unwrap_or_else(|| h.mesh(faces)).to_glb())).collect());
        let text = serde_json::to_string(&Answer { scene: &scene, glb }).map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
        Ok::<_, (StatusCode, String)>(text + "\n")
    });
    match tokio::time::timeout_at(deadline, job).await {
        Err(_) => error(StatusCode::GATEWAY_TIMEOUT, format!("the photo took longer than {} s", sh.limits.request_timeout.as_secs_f64())),
        Ok(Err(_)) => error(StatusCode::INTERNAL_SERVER_ERROR, "the worker stopped"),
        Ok(Ok(Err((status, m)))) => error(status, m),
        Ok(Ok(Ok(body))) => (StatusCode::OK, [(header::CONTENT_TYPE, "application/json")], Body::from(body)).into_response(),
    }
}

/// A reconstruct answer: the scene as `hands.json` holds it (the same fields in the same
/// order), and with `glb=1` each hand's GLB, base64.
#[derive(serde::Serialize)]
struct Answer<'a> {
    #[serde(flatten)]
    scene: &'a wildhand_pipeline::reconstruct::Scene,
    #[serde(skip_serializing_if = "Option::is_none")]
    glb: Option<Vec<String>>,
}

fn with_retry(mut r: Response) -> Response {
    r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
    r
}
