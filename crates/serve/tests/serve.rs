//! The server against the photo function it wraps (the same scene, to the bit), under load
//! (only 503s beyond its capacity, every answer right), against bad clients (each refused
//! or dropped, and the next request answered), and its drain (requests in flight are
//! answered after the shutdown signal). Loopback only; bounded in count and time.

use std::net::SocketAddr;
use std::time::Duration;
use wildhand_serve::load::{faults, load, request};
use wildhand_serve::{Limits, Server};

const T: Duration = Duration::from_secs(60);

/// A running server on the loopback address, and the handle that stops it.
struct Running {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<wildhand_serve::Summary>>,
}

impl Running {
    fn start(server: Server) -> Running {
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let (atx, arx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
            rt.block_on(async move {
                let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                atx.send(l.local_addr().unwrap()).unwrap();
                server
                    .serve(l, async {
                        let _ = rx.await;
                    })
                    .await
                    .unwrap()
            })
        });
        Running { addr: arx.recv().unwrap(), stop: Some(tx), thread: Some(thread) }
    }

    fn stop(mut self) -> wildhand_serve::Summary {
        let _ = self.stop.take().unwrap().send(());
        self.thread.take().unwrap().join().unwrap()
    }
}

fn loaded(limits: Limits) -> Option<Server> {
    let dir = wildhand_detect::models::default_dir();
    let s = Server::new(limits).unwrap();
    match s.load(&dir, false) {
        Ok(()) => Some(s),
        Err(e) => {
            wildhand_model::testing::require_or_skip(false, wildhand_model::testing::MODELS, &format!("detector models ({e})"));
            None
        }
    }
}

fn photo() -> Option<(std::path::PathBuf, Vec<u8>)> {
    let p = wildhand_model::testing::reference("wild/image_1.jpg")?;
    let b = std::fs::read(&p).unwrap();
    Some((p, b))
}

#[test]
fn before_the_models_load_it_is_alive_but_not_ready() {
    let r = Running::start(Server::new(Limits::default()).unwrap());
    let get = |p: &str| request(r.addr, "GET", p, b"", T).unwrap();
    assert_eq!(get("/healthz").status, 200);
    assert_eq!(get("/readyz").status, 503);
    let a = request(r.addr, "POST", "/v1/reconstruct", b"x", T).unwrap();
    assert_eq!((a.status, a.retry_after.as_deref()), (503, Some("1")));
    assert_eq!(get("/nope").status, 404);
    let m = String::from_utf8(get("/metrics").body).unwrap();
    assert!(m.contains("wildhand_requests_total{status=\"503\"} 1"), "{m}");
    let s = r.stop();
    assert_eq!(s.by_status.get(&503), Some(&1));
}

#[test]
fn a_photos_answer_is_the_photo_functions_scene() {
    let Some(server) = loaded(Limits { workers: 2, queue: 2, ..Limits::default() }) else { return };
    let Some((path, bytes)) = photo() else { return };
    let r = Running::start(server);
    let a = request(r.addr, "POST", "/v1/reconstruct?name=image_1.jpg", &bytes, T).unwrap();
    assert_eq!(a.status, 200, "{}", String::from_utf8_lossy(&a.body));
    // The photo function, called directly (as `reconstruct` calls it), on the same bytes:
    // the same text, so every number to the bit.
    let job = wildhand_pipeline::photo::PhotoJob::open(Default::default(), &wildhand_detect::models::default_dir(), false).unwrap();
    let want = job.run_bytes(&bytes, "image_1.jpg").unwrap().scene;
    assert_eq!(String::from_utf8(a.body).unwrap(), serde_json::to_string(&want).unwrap() + "\n");
    assert_eq!(want.hands.len(), 2, "{}", path.display());
    // glb=1: each hand's mesh too, as a GLB file (its magic and its length in the header).
    let a = request(r.addr, "POST", "/v1/reconstruct?name=image_1.jpg&glb=1", &bytes, T).unwrap();
    let got: serde_json::Value = serde_json::from_slice(&a.body).unwrap();
    let glbs = got["glb"].as_array().unwrap();
    assert_eq!(glbs.len(), 2);
    use base64::Engine;
    let g = base64::engine::general_purpose::STANDARD.decode(glbs[0].as_str().unwrap()).unwrap();
    assert_eq!((&g[..4], u32::from_le_bytes([g[8], g[9], g[10], g[11]]) as usize), (&b"glTF"[..], g.len()));
    // Options in the query: one hand, the network alone.
    let a = request(r.addr, "POST", "/v1/reconstruct?max_hands=1&solver=net", &bytes, T).unwrap();
    let one: serde_json::Value = serde_json::from_slice(&a.body).unwrap();
    assert_eq!((one["hands"].as_array().unwrap().len(), one["solver"].as_str()), (1, Some("net")));
    // Bad options: 400 naming the parameter.
    for (q, want) in [("max_hands=0", "max_hands must be 1 to 16"), ("solver=magic", "solver"), ("focal=-1", "focal must be a positive"), ("colour=red", "unknown parameter")] {
        let a = request(r.addr, "POST", &format!("/v1/reconstruct?{q}"), &bytes, T).unwrap();
        let msg = String::from_utf8_lossy(&a.body).into_owned();
        assert!(a.status == 400 && msg.contains(want), "{q}: {} {msg}", a.status);
    }
    let m = String::from_utf8(request(r.addr, "GET", "/metrics", b"", T).unwrap().body).unwrap();
    // Two photos of two hands and one of one.
    assert!(m.contains("wildhand_hands_found_total 5"), "{m}");
    r.stop();
}

#[test]
fn overload_gives_only_503s_and_bad_clients_are_refused() {
    let limits = Limits { workers: 1, queue: 1, body_bytes: 4 << 20, read_timeout: Duration::from_millis(800), ..Limits::default() };
    let Some(server) = loaded(limits.clone()) else { return };
    let Some((_, bytes)) = photo() else { return };
    let r = Running::start(server);
    let ok = request(r.addr, "POST", "/v1/reconstruct", &bytes, T).unwrap();
    assert_eq!(ok.status, 200);
    // Six clients at once against one worker and a queue of one: some wait, the rest get
    // 503 with Retry-After; every 200 is the same answer.
    let rep = load(r.addr, "/v1/reconstruct", &bytes, 6, 2, Some(&ok.body), T);
    assert_eq!(rep.requests, 12);
    assert!(rep.by_status.keys().all(|s| *s == 200 || *s == 503), "{:?}", rep.by_status);
    assert!(rep.by_status.get(&503).copied().unwrap_or(0) > 0, "overload was not refused: {:?}", rep.by_status);
    assert!(rep.by_status.get(&200).copied().unwrap_or(0) >= 2, "{:?}", rep.by_status);
    assert_eq!((rep.wrong, rep.unavailable_without_retry), (0, 0));
    // The bad clients: each refused or dropped.
    for f in faults(r.addr, &bytes, limits.body_bytes, Duration::from_millis(200), 12, T) {
        assert!(f.refused, "{}: got {}", f.what, f.status);
    }
    // And the server still answers, the same.
    let again = request(r.addr, "POST", "/v1/reconstruct", &bytes, T).unwrap();
    assert_eq!((again.status, again.body == ok.body), (200, true));
    let s = r.stop();
    assert!(s.by_status.get(&400).copied().unwrap_or(0) >= 3, "{:?}", s.by_status);
}

#[test]
fn the_shutdown_signal_drains_requests_in_flight() {
    let Some(server) = loaded(Limits { workers: 1, queue: 4, ..Limits::default() }) else { return };
    let Some((_, bytes)) = photo() else { return };
    let r = Running::start(server);
    let addr = r.addr;
    let clients: Vec<_> = (0..3)
        .map(|_| {
            let b = bytes.clone();
            std::thread::spawn(move || request(addr, "POST", "/v1/reconstruct", &b, T).unwrap().status)
        })
        .collect();
    // The signal comes while they are in flight (one solving, two waiting).
    std::thread::sleep(Duration::from_millis(300));
    let summary = r.stop();
    let statuses: Vec<u16> = clients.into_iter().map(|c| c.join().unwrap()).collect();
    assert_eq!(statuses, [200, 200, 200], "every request in flight is answered");
    assert_eq!(summary.by_status.get(&200), Some(&3));
    // Nothing listens afterwards.
    assert!(std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(500)).is_err());
}
