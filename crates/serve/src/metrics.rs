//! The server's Prometheus metrics: requests by status, their latency, the queue, the hands.

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// The metrics, registered once.
pub struct Metrics {
    registry: Registry,
    requests: Family<Vec<(String, String)>, Counter>,
    latency: Histogram,
    queue: Gauge,
    running: Gauge,
    hands: Counter,
    /// The same counts by status, for the summary a run ends with.
    by_status: Mutex<BTreeMap<u16, u64>>,
}

impl Metrics {
    /// Registered and at zero.
    pub fn new() -> Metrics {
        let mut registry = Registry::with_prefix("wildhand");
        let requests = Family::<Vec<(String, String)>, Counter>::default();
        let latency = Histogram::new(exponential_buckets(0.005, 2.0, 14));
        let (queue, running, hands) = (Gauge::default(), Gauge::default(), Counter::default());
        registry.register("requests", "Reconstruct requests answered, by HTTP status", requests.clone());
        registry.register("request_seconds", "Seconds from a reconstruct request's headers to its answer", latency.clone());
        registry.register("queue_depth", "Requests admitted and waiting for a worker", queue.clone());
        registry.register("workers_busy", "Workers solving a photo", running.clone());
        registry.register("hands_found", "Hands found in the photos answered", hands.clone());
        Metrics { registry, requests, latency, queue, running, hands, by_status: Mutex::new(BTreeMap::new()) }
    }

    /// One answered request.
    pub fn observe(&self, status: u16, seconds: f64) {
        self.requests.get_or_create(&vec![("status".to_string(), status.to_string())]).inc();
        self.latency.observe(seconds);
        if let Ok(mut m) = self.by_status.lock() {
            *m.entry(status).or_default() += 1;
        }
    }

    /// Hands found in one photo.
    pub fn hands(&self, n: usize) {
        self.hands.inc_by(n as u64);
    }

    /// The counts by status so far.
    pub fn by_status(&self) -> BTreeMap<u16, u64> {
        self.by_status.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// The text exposition, with the queue's depth and the busy workers now.
    pub fn encode(&self, waiting: usize, running: usize) -> String {
        self.queue.set(waiting as i64);
        self.running.set(running as i64);
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = encode(&mut out, &self.registry);
        out
    }
}
