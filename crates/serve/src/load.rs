//! A load and fault client for the server, on plain blocking sockets: concurrent clients
//! posting a photo (throughput, p50/p99 latency, statuses, and whether every answer is the
//! same), and the bad clients a server meets (truncated, empty, huge and wrong-type bodies,
//! a slow drip, a client that leaves mid-request). Bounded in count and time; for the
//! loopback address.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// One answer: its status (0 when none came) and body.
#[derive(Clone, Debug)]
pub struct Answer {
    /// The HTTP status; 0 when the connection ended without one.
    pub status: u16,
    /// The body.
    pub body: Vec<u8>,
    /// The `Retry-After` header, if any.
    pub retry_after: Option<String>,
}

/// Sends one request (`Connection: close`) and reads the answer, within `timeout`.
pub fn request(addr: SocketAddr, method: &str, path: &str, body: &[u8], timeout: Duration) -> std::io::Result<Answer> {
    let mut s = TcpStream::connect_timeout(&addr, timeout)?;
    s.set_read_timeout(Some(timeout))?;
    s.set_write_timeout(Some(timeout))?;
    let head = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/octet-stream\r\nContent-Length: {}\r\nConnection: close\r\n\r\n", body.len());
    s.write_all(head.as_bytes())?;
    // The server may answer (413, 503) before it reads the whole body, and close.
    let _ = s.write_all(body);
    read_answer(&mut s)
}

/// Reads an HTTP/1.1 answer to the end of the connection.
pub fn read_answer(s: &mut TcpStream) -> std::io::Result<Answer> {
    let mut raw = vec![];
    let _ = s.read_to_end(&mut raw);
    Ok(parse(&raw))
}

fn parse(raw: &[u8]) -> Answer {
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n");
    let Some(at) = split else { return Answer { status: 0, body: vec![], retry_after: None } };
    let head = String::from_utf8_lossy(&raw[..at]);
    let status = head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let retry_after = head.lines().find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case("retry-after")).map(|(_, v)| v.trim().to_string()));
    let mut body = raw[at + 4..].to_vec();
    if let Some(n) = head.lines().find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case("content-length")).and_then(|(_, v)| v.trim().parse::<usize>().ok())) {
        body.truncate(n);
    }
    Answer { status, body, retry_after }
}

/// A load run's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LoadReport {
    /// Concurrent clients.
    pub clients: usize,
    /// Requests sent.
    pub requests: usize,
    /// Answers by status (0: none came).
    pub by_status: BTreeMap<u16, usize>,
    /// `200` answers per second of the run.
    pub throughput: f64,
    /// The median latency of the `200` answers, ms.
    pub p50_ms: f64,
    /// Their 99th percentile, ms.
    pub p99_ms: f64,
    /// `200` answers whose body differs from `expect` (or from the first one's).
    pub wrong: usize,
    /// `503` answers without `Retry-After`.
    pub unavailable_without_retry: usize,
    /// Seconds the run took.
    pub seconds: f64,
}

/// `clients` threads each post `body` to `path` `per_client` times, one after another.
/// Every `200` answer is compared with `expect` (else with the first that came).
pub fn load(addr: SocketAddr, path: &str, body: &[u8], clients: usize, per_client: usize, expect: Option<&[u8]>, timeout: Duration) -> LoadReport {
    let t0 = Instant::now();
    let results: Vec<(Answer, f64)> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..clients)
            .map(|_| {
                s.spawn(move || {
                    (0..per_client)
                        .map(|_| {
                            let t = Instant::now();
                            let a = request(addr, "POST", path, body, timeout).unwrap_or(Answer { status: 0, body: vec![], retry_after: None });
                            (a, t.elapsed().as_secs_f64() * 1000.0)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    let seconds = t0.elapsed().as_secs_f64();
    let mut by_status = BTreeMap::new();
    for (a, _) in &results {
        *by_status.entry(a.status).or_insert(0) += 1;
    }
    let first = expect.map(|e| e.to_vec()).or_else(|| results.iter().find(|(a, _)| a.status == 200).map(|(a, _)| a.body.clone()));
    let wrong = results.iter().filter(|(a, _)| a.status == 200 && Some(&a.body) != first.as_ref()).count();
    let unavailable_without_retry = results.iter().filter(|(a, _)| a.status == 503 && a.retry_after.is_none()).count();
    let mut ok: Vec<f64> = results.iter().filter(|(a, _)| a.status == 200).map(|(_, ms)| *ms).collect();
    ok.sort_by(f64::total_cmp);
    let pct = |q: f64| if ok.is_empty() { f64::NAN } else { ok[((ok.len() - 1) as f64 * q).round() as usize] };
    LoadReport { clients, requests: results.len(), throughput: ok.len() as f64 / seconds.max(1e-9), p50_ms: pct(0.5), p99_ms: pct(0.99), wrong, unavailable_without_retry, by_status, seconds }
}

/// One bad client's outcome.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Fault {
    /// What the client did.
    pub what: String,
    /// The status it got (0: the connection was closed without one).
    pub status: u16,
    /// Whether that is a refusal the server should give for it.
    pub refused: bool,
}

/// The bad clients, one after another: a truncated JPEG, an empty body, a body over
/// `body_limit` bytes, a text file, a slow drip (one byte every `drip` until the server
/// gives up, at most `drip_bytes` bytes), and a client that leaves after half its body.
/// `photo` is a good JPEG.
pub fn faults(addr: SocketAddr, photo: &[u8], body_limit: usize, drip: Duration, drip_bytes: usize, timeout: Duration) -> Vec<Fault> {
    let post = |body: &[u8]| request(addr, "POST", "/v1/reconstruct", body, timeout).map(|a| a.status).unwrap_or(0);
    let mut out = vec![];
    let mut push = |what: &str, status: u16, ok: &[u16]| out.push(Fault { what: what.into(), status, refused: ok.contains(&status) });
    push("a truncated JPEG", post(&photo[..photo.len() / 2]), &[400]);
    push("an empty body", post(b""), &[400]);
    push("a text file", post(b"this is not a photo, it is text\n"), &[400]);
    // Over the limit: the declared length alone is refused.
    let huge = vec![0u8; body_limit + 1];
    push("a body over the limit", post(&huge), &[413]);
    // A slow drip: headers at once, then the body one byte at a time.
    let head = format!("POST /v1/reconstruct HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n", photo.len());
    push("a slow drip", dripped(addr, head.as_bytes(), &photo[..drip_bytes.min(photo.len())], drip, timeout), &[408, 0]);
    // A slow header: the server closes the connection.
    let header = b"POST /v1/reconstruct HTTP/1.1\r\nHost: x\r\n";
    push("headers sent one byte at a time", dripped(addr, b"", &header[..drip_bytes.min(header.len())], drip, timeout), &[408, 0]);
    // A client that leaves after half its body.
    let left = (|| -> std::io::Result<u16> {
        let mut s = TcpStream::connect_timeout(&addr, timeout)?;
        let head = format!("POST /v1/reconstruct HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\n\r\n", photo.len());
        s.write_all(head.as_bytes())?;
        s.write_all(&photo[..photo.len() / 2])?;
        drop(s);
        Ok(0)
    })()
    .unwrap_or(0);
    push("a client that leaves mid-body", left, &[0]);
    out
}

/// Sends `head` at once, then `slow` one byte every `drip` (stopping when the server stops
/// reading), and reads the answer: its status, 0 when the connection ended without one.
fn dripped(addr: SocketAddr, head: &[u8], slow: &[u8], drip: Duration, timeout: Duration) -> u16 {
    (|| -> std::io::Result<u16> {
        let mut s = TcpStream::connect_timeout(&addr, timeout)?;
        s.set_read_timeout(Some(timeout))?;
        s.write_all(head)?;
        for b in slow {
            if s.write_all(std::slice::from_ref(b)).is_err() {
                break;
            }
            std::thread::sleep(drip);
        }
        Ok(read_answer(&mut s)?.status)
    })()
    .unwrap_or(0)
}
