//! Boykov-Kolmogorov max-flow (Boykov and Kolmogorov, "An Experimental Comparison of
//! Min-Cut/Max-Flow Algorithms for Energy Minimization in Vision", PAMI 2004) on an
//! 8-connected pixel grid, in flat arrays: residual capacities per node and direction, net
//! terminal capacities, parent directions, tree labels, and the distance/timestamp
//! heuristic for adoption. No allocation per node.

use std::collections::VecDeque;

/// Neighbour offsets; direction `d`'s opposite is `d ^ 1`.
pub const DIRS: [(i32, i32); 8] = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)];

const TERMINAL: u8 = 8;
const NONE: u8 = 9;
const ORPHAN: u8 = 10;
const S: u8 = 0;
const T: u8 = 1;

/// A max-flow problem on a `width x height` grid. Inside, the grid is padded with a ring
/// of inert nodes (no capacity, never in a tree), so a neighbour is always a fixed offset
/// away and needs no bounds check.
#[derive(Clone, Debug)]
pub struct GridGraph {
    width: usize,
    height: usize,
    /// Padded row length.
    stride: usize,
    /// Index offset of each direction in the padded layout.
    offset: [isize; 8],
    /// Residual capacity of the arc from node `i` to its neighbour in direction `d`, at `8 i + d`.
    cap: Vec<f64>,
    /// Net terminal residual: positive from the source, negative to the sink.
    tr: Vec<f64>,
    flow: f64,
    parent: Vec<u8>,
    tree: Vec<u8>,
    ts: Vec<u32>,
    dist: Vec<u32>,
    active: Vec<bool>,
    queue: VecDeque<u32>,
    orphans: VecDeque<u32>,
    time: u32,
}

impl GridGraph {
    /// A grid with no capacities.
    pub fn new(width: usize, height: usize) -> Self {
        let stride = width + 2;
        let n = stride * (height + 2);
        let offset = DIRS.map(|(dx, dy)| dx as isize + dy as isize * stride as isize);
        GridGraph {
            width,
            height,
            stride,
            offset,
            cap: vec![0.0; 8 * n],
            tr: vec![0.0; n],
            flow: 0.0,
            parent: vec![NONE; n],
            tree: vec![S; n],
            ts: vec![0; n],
            dist: vec![0; n],
            active: vec![false; n],
            queue: VecDeque::new(),
            orphans: VecDeque::new(),
            time: 0,
        }
    }

    /// The pixel count.
    pub fn len(&self) -> usize {
        self.width * self.height
    }
    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The neighbour of pixel `i` in direction `d`, if inside the grid.
    pub fn neighbour(&self, i: usize, d: usize) -> Option<usize> {
        let (x, y) = ((i % self.width) as i32 + DIRS[d].0, (i / self.width) as i32 + DIRS[d].1);
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height).then(|| y as usize * self.width + x as usize)
    }

    /// The padded index of pixel `i`.
    #[inline]
    fn inner(&self, i: usize) -> usize {
        (i / self.width + 1) * self.stride + i % self.width + 1
    }

    #[inline]
    fn nb(&self, i: usize, d: u8) -> usize {
        (i as isize + self.offset[d as usize]) as usize
    }

    /// Sets the capacity of the arc from pixel `i` towards direction `d` (ignored off the grid).
    pub fn set_edge(&mut self, i: usize, d: usize, capacity: f64) {
        if self.neighbour(i, d).is_some() {
            let k = self.inner(i);
            self.cap[8 * k + d] = capacity.max(0.0);
        }
    }

    /// Adds terminal capacities: `source` from the source to pixel `i`, `sink` from it to the sink.
    pub fn add_terminal(&mut self, i: usize, source: f64, sink: f64) {
        let i = self.inner(i);
        let (s, t) = (source.max(0.0), sink.max(0.0));
        let net = self.tr[i] + s - t;
        // The part both terminals share flows straight through.
        self.flow += s.min(t);
        self.tr[i] = net;
    }

    fn activate(&mut self, i: usize) {
        if !self.active[i] {
            self.active[i] = true;
            self.queue.push_back(i as u32);
        }
    }

    /// Runs the algorithm and returns the maximum flow.
    pub fn maxflow(&mut self) -> f64 {
        let n = self.tr.len();
        for i in 0..n {
            if self.tr[i] > 0.0 {
                (self.tree[i], self.parent[i], self.ts[i], self.dist[i]) = (S, TERMINAL, 0, 1);
                self.activate(i);
            } else if self.tr[i] < 0.0 {
                (self.tree[i], self.parent[i], self.ts[i], self.dist[i]) = (T, TERMINAL, 0, 1);
                self.activate(i);
            } else {
                self.parent[i] = NONE;
            }
        }
        let mut current: Option<usize> = None;
        loop {
            let i = match current.take() {
                Some(i) if self.parent[i] != NONE => i,
                _ => loop {
                    match self.queue.pop_front() {
                        None => return self.flow,
                        Some(i) => {
                            let i = i as usize;
                            self.active[i] = false;
                            if self.parent[i] != NONE {
                                break i;
                            }
                        }
                    }
                },
            };
            // Growth: look for an arc into the other tree.
            let mut found: Option<(usize, usize, usize)> = None;
            let t = self.tree[i];
            for d in 0..8 {
                let j = self.nb(i, d as u8);
                let residual = if t == S { self.cap[8 * i + d] } else { self.cap[8 * j + (d ^ 1)] };
                if residual <= 0.0 {
                    continue;
                }
                if self.parent[j] == NONE {
                    (self.tree[j], self.parent[j], self.ts[j], self.dist[j]) = (t, (d ^ 1) as u8, self.ts[i], self.dist[i] + 1);
                    self.activate(j);
                } else if self.tree[j] != t {
                    found = Some(if t == S { (i, j, d) } else { (j, i, d ^ 1) });
                    break;
                } else if self.parent[j] != ORPHAN && self.ts[j] <= self.ts[i] && self.dist[j] > self.dist[i] {
                    (self.parent[j], self.ts[j], self.dist[j]) = ((d ^ 1) as u8, self.ts[i], self.dist[i] + 1);
                }
            }
            self.time = self.time.wrapping_add(1);
            if let Some((si, tj, d)) = found {
                // Keep growing from this node after the augmentation (it is not in the
                // queue; if adoption activates it meanwhile, it is simply seen twice).
                current = Some(i);
                self.augment(si, tj, d);
                self.adopt();
            }
        }
    }

    fn orphan(&mut self, i: usize) {
        self.parent[i] = ORPHAN;
        self.orphans.push_back(i as u32);
    }

    fn augment(&mut self, si: usize, tj: usize, d: usize) {
        let mut b = self.cap[8 * si + d];
        let mut k = si;
        loop {
            let p = self.parent[k];
            if p == TERMINAL {
                b = b.min(self.tr[k]);
                break;
            }
            let q = self.nb(k, p);
            b = b.min(self.cap[8 * q + (p as usize ^ 1)]);
            k = q;
        }
        let mut k = tj;
        loop {
            let p = self.parent[k];
            if p == TERMINAL {
                b = b.min(-self.tr[k]);
                break;
            }
            b = b.min(self.cap[8 * k + p as usize]);
            k = self.nb(k, p);
        }
        self.cap[8 * si + d] -= b;
        self.cap[8 * tj + (d ^ 1)] += b;
        let mut k = si;
        loop {
            let p = self.parent[k];
            if p == TERMINAL {
                self.tr[k] -= b;
                if self.tr[k] <= 0.0 {
                    self.tr[k] = 0.0;
                    self.orphan(k);
                }
                break;
            }
            let q = self.nb(k, p);
            let a = 8 * q + (p as usize ^ 1);
            self.cap[a] -= b;
            self.cap[8 * k + p as usize] += b;
            if self.cap[a] <= 0.0 {
                self.cap[a] = 0.0;
                self.orphan(k);
            }
            k = q;
        }
        let mut k = tj;
        loop {
            let p = self.parent[k];
            if p == TERMINAL {
                self.tr[k] += b;
                if self.tr[k] >= 0.0 {
                    self.tr[k] = 0.0;
                    self.orphan(k);
                }
                break;
            }
            let q = self.nb(k, p);
            let a = 8 * k + p as usize;
            self.cap[a] -= b;
            self.cap[8 * q + (p as usize ^ 1)] += b;
            if self.cap[a] <= 0.0 {
                self.cap[a] = 0.0;
                self.orphan(k);
            }
            k = q;
        }
        self.flow += b;
    }

    /// Whether `j`'s chain of parents reaches a terminal; returns its length.
    fn origin(&mut self, j: usize) -> Option<u32> {
        let mut k = j;
        let mut d = 0u32;
        loop {
            if self.ts[k] == self.time {
                d += self.dist[k];
                break;
            }
            let p = self.parent[k];
            d += 1;
            if p == TERMINAL {
                (self.ts[k], self.dist[k]) = (self.time, 1);
                break;
            }
            if p == ORPHAN || p == NONE {
                return None;
            }
            k = self.nb(k, p);
        }
        // Mark the path so later checks stop early.
        let mut k = j;
        let mut dd = d;
        while self.ts[k] != self.time {
            (self.ts[k], self.dist[k]) = (self.time, dd);
            dd -= 1;
            let p = self.parent[k];
            if p >= TERMINAL {
                break;
            }
            k = self.nb(k, p);
        }
        Some(d)
    }

    fn adopt(&mut self) {
        while let Some(o) = self.orphans.pop_front() {
            let o = o as usize;
            let t = self.tree[o];
            let mut best: Option<(u8, u32)> = None;
            for d in 0..8 {
                let j = self.nb(o, d as u8);
                let residual = if t == S { self.cap[8 * j + (d ^ 1)] } else { self.cap[8 * o + d] };
                if residual <= 0.0 || self.tree[j] != t || self.parent[j] == NONE || self.parent[j] == ORPHAN {
                    continue;
                }
                if let Some(dj) = self.origin(j)
                    && best.is_none_or(|(_, b)| dj < b)
                {
                    best = Some((d as u8, dj));
                }
            }
            if let Some((d, dj)) = best {
                (self.parent[o], self.ts[o], self.dist[o]) = (d, self.time, dj + 1);
                continue;
            }
            // No parent: o becomes free; neighbours that could grow into it become active,
            // and its children become orphans.
            for d in 0..8 {
                let j = self.nb(o, d as u8);
                if self.tree[j] != t || self.parent[j] == NONE {
                    continue;
                }
                let residual = if t == S { self.cap[8 * j + (d ^ 1)] } else { self.cap[8 * o + d] };
                if residual > 0.0 {
                    self.activate(j);
                }
                let pj = self.parent[j];
                if pj < TERMINAL && self.nb(j, pj) == o {
                    self.orphan(j);
                }
            }
            self.parent[o] = NONE;
        }
    }

    /// Whether node `i` ends on the source side of the minimum cut: every node not in the
    /// sink tree (nodes neither tree reached go with the source, as in OpenCV's GrabCut for
    /// nodes never reached). Both sides then form a minimum cut.
    pub fn source_side(&self, i: usize) -> bool {
        let i = self.inner(i);
        !(self.parent[i] != NONE && self.tree[i] == T)
    }

    /// The flow so far.
    pub fn flow(&self) -> f64 {
        self.flow
    }
}
