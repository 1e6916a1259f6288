//! `wildhand serve` as a user runs it: it prints where it listens, answers a photo with
//! the scene `wildhand reconstruct` writes for it (every number the same), and on SIGTERM
//! answers the request in flight, stops listening and exits 0. Loopback only.

mod common;
use common::*;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn serve_answers_as_reconstruct_does_and_drains_on_sigterm() {
    if !have_models() {
        return;
    }
    let Some(photo) = wildhand_model::testing::reference("wild/image_1.jpg") else { return };
    let bytes = std::fs::read(&photo).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_wildhand")).args(["serve", "--addr", "127.0.0.1:0", "--workers", "1"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr: std::net::SocketAddr = line.split("http://").nth(1).and_then(|r| r.split_whitespace().next()).unwrap_or_else(|| panic!("no address in {line:?}")).parse().unwrap();
    line.clear();
    err.read_line(&mut line).unwrap();
    assert!(line.contains("ready"), "{line:?}");
    let t = Duration::from_secs(120);
    // The same scene as `reconstruct` writes for the photo (but the photo's name).
    let a = wildhand_serve::load::request(addr, "POST", "/v1/reconstruct?name=image_1.jpg", &bytes, t).unwrap();
    assert_eq!(a.status, 200, "{}", String::from_utf8_lossy(&a.body));
    let out = tmp("rec");
    let (ok, _, e) = wildhand(&["reconstruct", photo.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{e}");
    let mut cli = json(&out.join("hands.json"));
    let mut served: serde_json::Value = serde_json::from_slice(&a.body).unwrap();
    cli["image"] = serde_json::Value::Null;
    served["image"] = serde_json::Value::Null;
    assert!(cli == served, "the served scene differs from reconstruct's hands.json");
    // A request in flight when SIGTERM comes is answered; then the process exits 0.
    let b = bytes.clone();
    let inflight = std::thread::spawn(move || wildhand_serve::load::request(addr, "POST", "/v1/reconstruct", &b, t).unwrap().status);
    std::thread::sleep(Duration::from_millis(200));
    let killed = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    assert_eq!(inflight.join().unwrap(), 200);
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut stdout).unwrap();
    assert!(stdout.contains("drained and stopped") && stdout.contains("200: 2"), "{stdout}");
    assert!(std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(300)).is_err(), "still listening");
}

#[test]
fn bad_limits_are_named() {
    for (args, want) in [(&["--workers", "0"][..], "--workers must be 1 to 1024"), (&["--timeout=-1"][..], "--timeout must be a positive"), (&["--addr", "nonsense"][..], "nonsense: cannot listen")] {
        let (ok, _, e) = wildhand(&[&["serve", "--quiet"][..], args].concat());
        assert!(!ok && e.contains(want), "{args:?}: {e}");
    }
}
