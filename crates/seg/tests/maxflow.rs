//! The grid max-flow against an independent, plain Edmonds-Karp on the same graphs.

use std::collections::VecDeque;
use wildhand_model::rng::SplitMix64;
use wildhand_seg::maxflow::{DIRS, GridGraph};

/// Edmonds-Karp on a dense capacity matrix (node n = source, n + 1 = sink).
fn edmonds_karp(mut cap: Vec<Vec<f64>>, s: usize, t: usize) -> f64 {
    let n = cap.len();
    let mut flow = 0.0;
    loop {
        let mut prev = vec![usize::MAX; n];
        prev[s] = s;
        let mut q = VecDeque::from([s]);
        while let Some(u) = q.pop_front() {
            for v in 0..n {
                if prev[v] == usize::MAX && cap[u][v] > 1e-12 {
                    prev[v] = u;
                    q.push_back(v);
                }
            }
        }
        if prev[t] == usize::MAX {
            return flow;
        }
        let mut b = f64::MAX;
        let mut v = t;
        while v != s {
            b = b.min(cap[prev[v]][v]);
            v = prev[v];
        }
        let mut v = t;
        while v != s {
            cap[prev[v]][v] -= b;
            cap[v][prev[v]] += b;
            v = prev[v];
        }
        flow += b;
    }
}

#[test]
fn same_flow_as_edmonds_karp_on_random_grids() {
    let mut rng = SplitMix64::new(2004);
    for trial in 0..300 {
        let (w, h) = (1 + (rng.uniform() * 7.0) as usize, 1 + (rng.uniform() * 6.0) as usize);
        let n = w * h;
        let mut g = GridGraph::new(w, h);
        let mut dense = vec![vec![0.0; n + 2]; n + 2];
        let sparse = rng.uniform() < 0.5;
        let draw = |rng: &mut SplitMix64| if sparse && rng.uniform() < 0.5 { 0.0 } else { (rng.uniform() * 10.0).floor() };
        for i in 0..n {
            for d in 0..8 {
                if let Some(j) = g.neighbour(i, d) {
                    let c = draw(&mut rng);
                    g.set_edge(i, d, c);
                    dense[i][j] = c;
                }
            }
            let (s, t) = (draw(&mut rng), draw(&mut rng));
            g.add_terminal(i, s, t);
            dense[n][i] += s;
            dense[i][n + 1] += t;
        }
        let orig = dense.clone();
        let want = edmonds_karp(dense, n, n + 1);
        let got = g.maxflow();
        assert!((got - want).abs() < 1e-9, "trial {trial} ({w}x{h}): BK {got}, Edmonds-Karp {want}");
        // The reported sides form a cut of that capacity.
        let side: Vec<bool> = (0..n).map(|i| g.source_side(i)).collect();
        let mut cut = 0.0;
        for i in 0..n {
            if side[i] {
                cut += orig[i][n + 1];
                for j in 0..n {
                    if !side[j] {
                        cut += orig[i][j];
                    }
                }
            } else {
                cut += orig[n][i];
            }
        }
        assert!((cut - want).abs() < 1e-9, "trial {trial}: cut {cut} vs flow {want}");
    }
    let _ = DIRS;
}
