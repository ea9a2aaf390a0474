//! Grid algorithms on the rasterised map: A* ([`astar`]), Dijkstra distance fields
//! ([`DistanceField`], [`GoalDistance`]), the free cells the team can reach
//! ([`reachable_cells`]) and string pulling ([`shorten`]); polylines are in
//! [`polyline`](super::polyline), assignment in [`assignment`](super::assignment).
//!
//! Alg. 3's path γ is a shortest path for one robot from the base x_0 to the leader's
//! goal x_ℓ,g on the map rasterised and inflated by the robot radius (8-connected, no
//! corner cutting), read off the base's [`DistanceField`] (one Dijkstra per world,
//! [`Planner::shortest_path`](super::Planner::shortest_path)) and shortened by string
//! pulling over free cells; [`grid_route`] is the same between any two points by A*
//! (octile heuristic). The chain sampler's guides use the same grids and fields.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

use crate::Point;
use crate::world::OccupancyGrid;

/// A grid cell (column, row).
pub type Cell = (usize, usize);

#[derive(Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    idx: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, then larger g (deeper first), then index: a total, deterministic order.
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| self.g.total_cmp(&other.g))
            .then_with(|| other.idx.cmp(&self.idx))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// True when cell (c, r) is an obstacle.
#[inline]
fn occ(grid: &OccupancyGrid, c: usize, r: usize) -> bool {
    grid.occupied[r * grid.width + c]
}

fn octile(a: Cell, b: Cell) -> f64 {
    let dx = a.0.abs_diff(b.0) as f64;
    let dy = a.1.abs_diff(b.1) as f64;
    dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
}

/// The 8-neighbourhood moves that do not cut a blocked corner, with their costs (in cells).
fn neighbours(grid: &OccupancyGrid, (c, r): Cell) -> impl Iterator<Item = (Cell, f64)> + '_ {
    const MOVES: [(i64, i64); 8] = [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ];
    let (w, h) = (grid.width as i64, grid.height as i64);
    let (c, r) = (c as i64, r as i64);
    let free =
        |c: i64, r: i64| c >= 0 && r >= 0 && c < w && r < h && !occ(grid, c as usize, r as usize);
    // Each cell is read once: a diagonal move needs its own cell and the two orthogonal
    // ones it passes between, which are the first four moves.
    let open: [bool; 8] = MOVES.map(|(dc, dr)| free(c + dc, r + dr));
    let side = move |d: i64, k_plus: usize, k_minus: usize| {
        if d > 0 { open[k_plus] } else { open[k_minus] }
    };
    (0..8).filter_map(move |k| {
        let (dc, dr) = MOVES[k];
        if !open[k] {
            return None;
        }
        let diagonal = dc != 0 && dr != 0;
        if diagonal && !(side(dc, 0, 1) && side(dr, 2, 3)) {
            return None;
        }
        let cost = if diagonal {
            std::f64::consts::SQRT_2
        } else {
            1.0
        };
        Some((((c + dc) as usize, (r + dr) as usize), cost))
    })
}

/// A* on `grid` from `start` to `goal` (both must be free). Returns the cells of a
/// shortest 8-connected path (no corner cutting) and its length in cells, or `None`.
pub fn astar(grid: &OccupancyGrid, start: Cell, goal: Cell) -> Option<(Vec<Cell>, f64)> {
    if occ(grid, start.0, start.1) || occ(grid, goal.0, goal.1) {
        return None;
    }
    SCRATCH.with(|s| s.borrow_mut().astar(grid, start, goal))
}

thread_local! {
    /// The per-cell arrays of A* and Dijkstra, reused by every search on this thread.
    static SCRATCH: std::cell::RefCell<SearchScratch> = std::cell::RefCell::new(SearchScratch::default());
}

/// Per-cell state of a grid search that needs no clearing between searches: an entry is
/// valid only where its stamp is the current search's, so a short search costs what it
/// explores, not the size of the grid.
#[derive(Default)]
struct SearchScratch {
    search: u32,
    /// The search that last reached each cell (its `g` and `parent` are valid then).
    seen: Vec<u32>,
    /// The search that last closed each cell.
    closed: Vec<u32>,
    g: Vec<f64>,
    parent: Vec<usize>,
    open: OpenSet,
}

/// The open set of A* and Dijkstra, a priority queue in the order of [`Open`] whose
/// entries are bucketed by ⌊f⌋: a search pops keys that never fall below the last one
/// popped (the octile heuristic is consistent), so only the current bucket needs to be a
/// heap, and a push beyond it is an append. A key that rounding puts below the current
/// bucket joins the current one, so every pop is the least entry, as a single heap's.
#[derive(Default)]
struct OpenSet {
    /// The current bucket's index.
    current: usize,
    /// The entries of the current bucket and below.
    heap: BinaryHeap<Open>,
    /// The entries of later buckets, by index.
    later: Vec<Vec<Open>>,
    /// How many entries `later` holds.
    pending: usize,
}

impl OpenSet {
    fn clear(&mut self) {
        self.current = 0;
        self.heap.clear();
        self.later.iter_mut().for_each(Vec::clear);
        self.pending = 0;
    }

    fn push(&mut self, entry: Open) {
        // Keys are finite and non-negative: the cast is the floor.
        let b = entry.f as usize;
        if b <= self.current {
            self.heap.push(entry);
            return;
        }
        if self.later.len() <= b {
            self.later.resize_with(b + 1, Vec::new);
        }
        self.later[b].push(entry);
        self.pending += 1;
    }

    fn pop(&mut self) -> Option<Open> {
        while self.heap.is_empty() && self.pending > 0 {
            self.current += 1;
            if let Some(bucket) = self.later.get_mut(self.current) {
                self.pending -= bucket.len();
                self.heap.extend(bucket.drain(..));
            }
        }
        self.heap.pop()
    }
}

impl SearchScratch {
    /// Starts a search over a grid of `n` cells from cell index `i0` with key `f0`, and
    /// returns its stamp.
    fn begin(&mut self, n: usize, i0: usize, f0: f64) -> u32 {
        if self.seen.len() != n || self.search == u32::MAX {
            self.seen = vec![0; n];
            self.closed = vec![0; n];
            self.g = vec![f64::INFINITY; n];
            self.parent = vec![usize::MAX; n];
            self.search = 0;
        }
        self.search += 1;
        let now = self.search;
        self.open.clear();
        self.seen[i0] = now;
        self.g[i0] = 0.0;
        self.parent[i0] = usize::MAX;
        self.open.push(Open {
            f: f0,
            g: 0.0,
            idx: i0,
        });
        now
    }

    /// Relaxes the edge from closed cell `i` (at `gc`) to `j` at cost `cost`; `h` is `j`'s
    /// heuristic (0 for Dijkstra).
    fn relax(&mut self, now: u32, i: usize, gc: f64, j: usize, cost: f64, h: f64) {
        let cand = gc + cost;
        let g_j = if self.seen[j] == now {
            self.g[j]
        } else {
            f64::INFINITY
        };
        if self.closed[j] != now && cand < g_j {
            self.seen[j] = now;
            self.g[j] = cand;
            self.parent[j] = i;
            self.open.push(Open {
                f: cand + h,
                g: cand,
                idx: j,
            });
        }
    }

    /// The next open cell to close, with its `g`; `None` when the open set is empty.
    fn close_next(&mut self, now: u32) -> Option<(usize, f64)> {
        while let Some(Open { g, idx, .. }) = self.open.pop() {
            if self.closed[idx] != now {
                self.closed[idx] = now;
                return Some((idx, g));
            }
        }
        None
    }

    fn astar(&mut self, grid: &OccupancyGrid, start: Cell, goal: Cell) -> Option<(Vec<Cell>, f64)> {
        let w = grid.width;
        let idx = |(c, r): Cell| r * w + c;
        let now = self.begin(grid.width * grid.height, idx(start), octile(start, goal));
        while let Some((i, gc)) = self.close_next(now) {
            let cell = (i % w, i / w);
            if cell == goal {
                let mut path = vec![cell];
                let mut k = i;
                while self.parent[k] != usize::MAX {
                    k = self.parent[k];
                    path.push((k % w, k / w));
                }
                path.reverse();
                return Some((path, gc));
            }
            for (nb, cost) in neighbours(grid, cell) {
                self.relax(now, i, gc, idx(nb), cost, octile(nb, goal));
            }
        }
        None
    }

    /// Dijkstra from the free cell `source` that stops once the distances it settles,
    /// times `resolution_m`, reach `horizon_m`; calls `settle(cell index, distance,
    /// parent index)` for every cell it settles, in order of distance. With `weight`, a
    /// step costs its length times the mean factor of the two cells it joins.
    fn dijkstra(
        &mut self,
        grid: &OccupancyGrid,
        source: Cell,
        weight: Option<&[f64]>,
        horizon_m: f64,
        mut settle: impl FnMut(usize, f64, usize),
    ) {
        let w = grid.width;
        let now = self.begin(grid.width * grid.height, source.1 * w + source.0, 0.0);
        while let Some((i, gc)) = self.close_next(now) {
            if gc * grid.resolution_m >= horizon_m {
                break;
            }
            settle(i, gc, self.parent[i]);
            for (nb, cost) in neighbours(grid, (i % w, i / w)) {
                let j = nb.1 * w + nb.0;
                let cost = weight.map_or(cost, |f| cost * 0.5 * (f[i] + f[j]));
                self.relax(now, i, gc, j, cost, 0.0);
            }
        }
    }
}

/// Shortest 8-connected distances (no corner cutting, the moves of [`astar`]) from one
/// source cell to every cell, with the parent of each cell on a shortest path: one
/// Dijkstra answers "the shortest path from the base to here" for every cell at once.
#[derive(Clone, Debug)]
pub struct DistanceField {
    width: usize,
    /// Distance in cells; infinite where unreachable.
    dist: Vec<f64>,
    /// Parent cell index on a shortest path to the source; `usize::MAX` at the source and
    /// where unreachable.
    parent: Vec<usize>,
}

impl DistanceField {
    /// Dijkstra over `grid` from `source` (which must be free; otherwise nothing is
    /// reachable).
    pub fn new(grid: &OccupancyGrid, source: Cell) -> Self {
        Self::weighted(grid, source, None)
    }

    /// Dijkstra with a cost factor per cell (row-major, ≥ 1): a step costs its length
    /// times the mean factor of the two cells it joins. `None` weighs every cell 1.
    pub fn weighted(grid: &OccupancyGrid, source: Cell, weight: Option<&[f64]>) -> Self {
        let n = grid.width * grid.height;
        let mut dist = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        if is_free(grid, source) {
            SCRATCH.with(|s| {
                s.borrow_mut()
                    .dijkstra(grid, source, weight, f64::INFINITY, |i, d, p| {
                        dist[i] = d;
                        parent[i] = p;
                    })
            });
        }
        Self {
            width: grid.width,
            dist,
            parent,
        }
    }

    /// Distance from the source to `cell`, in cells (infinite when unreachable).
    pub fn distance(&self, cell: Cell) -> f64 {
        self.dist[cell.1 * self.width + cell.0]
    }

    /// The cells of a shortest path from the source to `cell`, source first; `None` when
    /// `cell` is unreachable.
    pub fn path_to(&self, cell: Cell) -> Option<Vec<Cell>> {
        let mut k = cell.1 * self.width + cell.0;
        if !self.dist[k].is_finite() {
            return None;
        }
        let mut out = vec![cell];
        while self.parent[k] != usize::MAX {
            k = self.parent[k];
            out.push((k % self.width, k / self.width));
        }
        out.reverse();
        Some(out)
    }
}

/// True when `cell` is in the grid and free.
fn is_free(grid: &OccupancyGrid, (c, r): Cell) -> bool {
    c < grid.width && r < grid.height && !occ(grid, c, r)
}

/// Distances to one goal around the walls: the 8-connected grid distance of
/// [`DistanceField`] on `grid`, from the nearest free cell of a point on a blocked cell
/// (within `snap` steps; a disk in a doorway can sit on a conservatively inflated cell),
/// as far as a horizon.
#[derive(Clone, Debug)]
pub struct GoalDistance {
    grid: Arc<OccupancyGrid>,
    /// The cells nearer than the horizon, by cell index, with their distances in cells.
    near: Vec<(usize, f64)>,
    snap: usize,
}

impl GoalDistance {
    /// One Dijkstra from `goal` over `grid`, as far as `horizon_m`: distances below it
    /// are exact, the others read infinite (a caller that only asks whether a point is
    /// nearer than the horizon gets the answer of a full Dijkstra). It keeps only the
    /// cells it settles, so a short horizon costs what it explores, not the grid.
    pub fn new(grid: Arc<OccupancyGrid>, goal: Point, snap: usize, horizon_m: f64) -> Self {
        let mut near = Vec::new();
        if let Some(c) = nearest_free_cell(&grid, cell_of(&grid, goal), snap) {
            SCRATCH.with(|s| {
                s.borrow_mut()
                    .dijkstra(&grid, c, None, horizon_m, |i, d, _| near.push((i, d)))
            });
        }
        near.sort_unstable_by_key(|&(i, _)| i);
        Self { grid, near, snap }
    }

    /// The distance from `p` to the goal, metres; infinite beyond the horizon and when no
    /// path is known.
    pub fn at(&self, p: Point) -> f64 {
        let Some((c, r)) = nearest_free_cell(&self.grid, cell_of(&self.grid, p), self.snap) else {
            return f64::INFINITY;
        };
        let k = r * self.grid.width + c;
        self.near
            .binary_search_by_key(&k, |&(i, _)| i)
            .map_or(f64::INFINITY, |at| self.near[at].1 * self.grid.resolution_m)
    }
}

/// The free cell nearest (in steps of a breadth-first search) to `from`, within
/// `max_steps` rings; `from` itself when free.
pub fn nearest_free_cell(grid: &OccupancyGrid, from: Cell, max_steps: usize) -> Option<Cell> {
    if !occ(grid, from.0, from.1) {
        return Some(from);
    }
    let (w, h) = (grid.width as i64, grid.height as i64);
    let mut seen = std::collections::BTreeSet::new();
    let mut frontier = vec![from];
    seen.insert(from);
    for _ in 0..max_steps {
        let mut next = Vec::new();
        for &(c, r) in &frontier {
            for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if nc < 0 || nr < 0 || nc >= w || nr >= h {
                    continue;
                }
                let cell = (nc as usize, nr as usize);
                if seen.insert(cell) {
                    if !occ(grid, cell.0, cell.1) {
                        return Some(cell);
                    }
                    next.push(cell);
                }
            }
        }
        frontier = next;
    }
    None
}

/// The cells reachable from any of `seeds` by 8-connected moves without corner cutting
/// (the moves of [`astar`]); blocked seeds are skipped. Row-major like the grid.
pub fn reachable_cells(grid: &OccupancyGrid, seeds: &[Cell]) -> Vec<bool> {
    let w = grid.width;
    let mut seen = vec![false; grid.occupied.len()];
    let mut stack = Vec::new();
    for &(c, r) in seeds {
        if c < grid.width && r < grid.height && !occ(grid, c, r) && !seen[r * w + c] {
            seen[r * w + c] = true;
            stack.push((c, r));
        }
    }
    while let Some(cell) = stack.pop() {
        for ((c, r), _) in neighbours(grid, cell) {
            if !seen[r * w + c] {
                seen[r * w + c] = true;
                stack.push((c, r));
            }
        }
    }
    seen
}

/// The cell containing `p`, clamped to the grid.
pub fn cell_of(grid: &OccupancyGrid, p: Point) -> Cell {
    let c = ((p.x - grid.origin.x) / grid.resolution_m)
        .floor()
        .clamp(0.0, (grid.width - 1) as f64);
    let r = ((p.y - grid.origin.y) / grid.resolution_m)
        .floor()
        .clamp(0.0, (grid.height - 1) as f64);
    (c as usize, r as usize)
}

/// The centre of `cell`.
pub fn cell_center(grid: &OccupancyGrid, (c, r): Cell) -> Point {
    Point::new(
        grid.origin.x + (c as f64 + 0.5) * grid.resolution_m,
        grid.origin.y + (r as f64 + 0.5) * grid.resolution_m,
    )
}

/// A shortest obstacle-free path for one robot on `grid` from `from` to `to`: A* between
/// the nearest free cells (within `snap` cells), string-pulled, with the exact ends.
pub fn grid_route(grid: &OccupancyGrid, from: Point, to: Point, snap: usize) -> Option<Vec<Point>> {
    let s = nearest_free_cell(grid, cell_of(grid, from), snap)?;
    let t = nearest_free_cell(grid, cell_of(grid, to), snap)?;
    let (cells, _) = astar(grid, s, t)?;
    let mut pts: Vec<Point> = cells.into_iter().map(|c| cell_center(grid, c)).collect();
    pts = shorten(grid, &pts);
    pts.insert(0, from);
    pts.push(to);
    pts.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
    Some(pts)
}

/// True when every cell the segment a–b touches (a supercover traversal, in cell units
/// with cell centres at integer + ½) is free.
pub fn grid_line_is_free(grid: &OccupancyGrid, a: Point, b: Point) -> bool {
    let line = LineSamples::new(grid, a, b);
    (0..=line.n).all(|k| line.sample_is_free(grid, k))
}

/// The samples [`grid_line_is_free`] tests along a segment: every quarter cell, in cell
/// units, the cells around each sample point. Conservative enough on a grid that is
/// already inflated.
struct LineSamples {
    a: (f64, f64),
    b: (f64, f64),
    /// Samples `0..=n`.
    n: usize,
}

impl LineSamples {
    fn new(grid: &OccupancyGrid, a: Point, b: Point) -> Self {
        let res = grid.resolution_m;
        let to_cell = |p: Point| ((p.x - grid.origin.x) / res, (p.y - grid.origin.y) / res);
        let (a, b) = (to_cell(a), to_cell(b));
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let n = (len * 4.0).ceil().max(1.0) as usize;
        Self { a, b, n }
    }

    /// Sample `k`, in cell units.
    fn point(&self, k: usize) -> (f64, f64) {
        let t = k as f64 / self.n as f64;
        (
            self.a.0 + t * (self.b.0 - self.a.0),
            self.a.1 + t * (self.b.1 - self.a.1),
        )
    }

    /// True when the cells within a quarter cell of sample `k` are in the grid and free.
    fn sample_is_free(&self, grid: &OccupancyGrid, k: usize) -> bool {
        let (x, y) = self.point(k);
        let (w, h) = (grid.width as f64, grid.height as f64);
        [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)]
            .iter()
            .all(|&(ox, oy)| {
                let (u, v) = (x + ox, y + oy);
                // In the grid iff 0 ≤ u < width (likewise v); there truncation is the floor.
                u >= 0.0 && v >= 0.0 && u < w && v < h && !occ(grid, u as usize, v as usize)
            })
    }
}

/// Occupied-cell counts over rectangles of a grid (a summed-area table of the cells
/// around a path), so that [`shorten`] passes a stretch of a line whose neighbourhood is
/// free in O(1) and samples only the stretches near walls: the answer is exactly that of
/// [`grid_line_is_free`].
struct FreeBoxes {
    /// Cell range covered: columns `c0..c0 + w`, rows `r0..r0 + h`.
    c0: i64,
    r0: i64,
    w: i64,
    h: i64,
    /// `sum[(r + 1)·(w + 1) + c + 1]`: occupied cells in rows `r0..=r0 + r`, columns
    /// `c0..=c0 + c`.
    sum: Vec<u32>,
}

impl FreeBoxes {
    /// The table over the cells of `grid` within three cells of the bounding box of
    /// `points` (every line between them lies in that box).
    fn around(grid: &OccupancyGrid, points: &[Point]) -> Self {
        let res = grid.resolution_m;
        let cell = |v: f64, o: f64| ((v - o) / res).floor() as i64;
        let (mut lo_c, mut hi_c, mut lo_r, mut hi_r) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        for p in points {
            let (c, r) = (cell(p.x, grid.origin.x), cell(p.y, grid.origin.y));
            lo_c = lo_c.min(c);
            hi_c = hi_c.max(c);
            lo_r = lo_r.min(r);
            hi_r = hi_r.max(r);
        }
        let c0 = (lo_c - 3).max(0);
        let r0 = (lo_r - 3).max(0);
        let c1 = (hi_c + 3).min(grid.width as i64 - 1);
        let r1 = (hi_r + 3).min(grid.height as i64 - 1);
        let (w, h) = ((c1 - c0 + 1).max(0), (r1 - r0 + 1).max(0));
        let stride = (w + 1) as usize;
        let mut sum = vec![0u32; stride * (h + 1) as usize];
        for r in 0..h {
            let mut row = 0u32;
            for c in 0..w {
                row += u32::from(occ(grid, (c0 + c) as usize, (r0 + r) as usize));
                let k = (r + 1) as usize * stride + (c + 1) as usize;
                sum[k] = sum[k - stride] + row;
            }
        }
        Self { c0, r0, w, h, sum }
    }

    /// True when the cells within a quarter cell of the box with corners `p` and `q`
    /// (cell units) are inside the table and free: the cells [`LineSamples`] tests for
    /// every sample between two samples `p` and `q` (a sample's coordinates are monotone
    /// in its index, also in floating point).
    fn box_is_free(&self, p: (f64, f64), q: (f64, f64)) -> bool {
        let lo_c = (p.0.min(q.0) - 0.25).floor() as i64;
        let hi_c = (p.0.max(q.0) + 0.25).floor() as i64;
        let lo_r = (p.1.min(q.1) - 0.25).floor() as i64;
        let hi_r = (p.1.max(q.1) + 0.25).floor() as i64;
        if lo_c < self.c0 || lo_r < self.r0 || hi_c >= self.c0 + self.w || hi_r >= self.r0 + self.h
        {
            return false;
        }
        let stride = (self.w + 1) as usize;
        let at =
            |r: i64, c: i64| self.sum[(r - self.r0) as usize * stride + (c - self.c0) as usize];
        let blocked =
            at(hi_r + 1, hi_c + 1) + at(lo_r, lo_c) - at(lo_r, hi_c + 1) - at(hi_r + 1, lo_c);
        blocked == 0
    }

    /// [`grid_line_is_free`] for a–b, by stretches: a stretch of samples whose box is
    /// free passes at once, a short one is sampled, a long one is halved. The samples lie
    /// between their stretch's ends, so the answer is that of sampling every one.
    fn line_is_free(&self, grid: &OccupancyGrid, a: Point, b: Point) -> bool {
        let line = LineSamples::new(grid, a, b);
        let mut stack = vec![(0, line.n)];
        while let Some((k0, k1)) = stack.pop() {
            if self.box_is_free(line.point(k0), line.point(k1)) {
                continue;
            }
            if k1 - k0 <= SAMPLED_STRETCH {
                if !(k0..=k1).all(|k| line.sample_is_free(grid, k)) {
                    return false;
                }
                continue;
            }
            let mid = k0 + (k1 - k0) / 2;
            stack.push((mid + 1, k1));
            stack.push((k0, mid));
        }
        true
    }
}

/// Samples in a stretch short enough to test one by one rather than halve (one cell).
const SAMPLED_STRETCH: usize = 4;

/// String pulling: keeps a vertex only when the straight line from the last kept vertex
/// to the next one would cross a blocked cell.
pub fn shorten(grid: &OccupancyGrid, points: &[Point]) -> Vec<Point> {
    if points.len() <= 2 {
        return points.to_vec();
    }
    let boxes = FreeBoxes::around(grid, points);
    let visible = |a: Point, b: Point| boxes.line_is_free(grid, a, b);
    let mut out = vec![points[0]];
    let mut anchor = 0;
    let mut i = 1;
    while i < points.len() {
        // Find the farthest vertex visible from the anchor.
        let mut j = i;
        while j + 1 < points.len() && visible(points[anchor], points[j + 1]) {
            j += 1;
        }
        out.push(points[j]);
        anchor = j;
        i = j + 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::polyline::polyline_length;

    fn grid_from(rows: &[&str]) -> OccupancyGrid {
        // rows[0] is the top row; row 0 of the grid is the bottom.
        let h = rows.len();
        let w = rows[0].len();
        let mut g = OccupancyGrid {
            width: w,
            height: h,
            resolution_m: 1.0,
            origin: Point::origin(),
            occupied: vec![false; w * h],
        };
        for (k, line) in rows.iter().enumerate() {
            for (c, ch) in line.chars().enumerate() {
                set(&mut g, c, h - 1 - k, ch == '#');
            }
        }
        g
    }

    fn set(g: &mut OccupancyGrid, c: usize, r: usize, v: bool) {
        let w = g.width;
        g.occupied[r * w + c] = v;
    }

    /// Dijkstra without heuristic, the reference for A*.
    fn dijkstra(grid: &OccupancyGrid, s: Cell, t: Cell) -> Option<f64> {
        let w = grid.width;
        let n = w * grid.height;
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[s.1 * w + s.0] = 0.0;
        loop {
            let mut best = None;
            for i in 0..n {
                if !done[i] && dist[i].is_finite() && best.is_none_or(|b: usize| dist[i] < dist[b])
                {
                    best = Some(i);
                }
            }
            let i = best?;
            done[i] = true;
            if i == t.1 * w + t.0 {
                return Some(dist[i]);
            }
            for (nb, c) in neighbours(grid, (i % w, i / w)) {
                let j = nb.1 * w + nb.0;
                dist[j] = dist[j].min(dist[i] + c);
            }
        }
    }

    /// A maze with a dead end and a detour, shared by the path tests.
    const MAZE: [&str; 8] = [
        "..........",
        ".######...",
        "......#...",
        "..#...#.#.",
        "..#.###.#.",
        "..#.....#.",
        "..#######.",
        "..........",
    ];

    #[test]
    fn astar_is_obstacle_free_and_as_short_as_dijkstra() {
        let g = grid_from(&MAZE);
        for (s, t) in [
            ((0, 0), (9, 7)),
            ((3, 2), (7, 5)),
            ((0, 7), (9, 0)),
            ((5, 4), (5, 4)),
        ] {
            let (path, len) = astar(&g, s, t).expect("reachable");
            assert_eq!(path[0], s);
            assert_eq!(*path.last().unwrap(), t);
            for w in path.windows(2) {
                assert!(!occ(&g, w[1].0, w[1].1));
                assert!(w[0].0.abs_diff(w[1].0) <= 1 && w[0].1.abs_diff(w[1].1) <= 1);
            }
            let reference = dijkstra(&g, s, t).unwrap();
            assert!(
                (len - reference).abs() < 1e-9,
                "A* {len} vs Dijkstra {reference}"
            );
        }
        // A walled-in cell is unreachable.
        let boxed = grid_from(&["#####", "#...#", "#.#.#", "#...#", "#####"]);
        let mut closed = boxed.clone();
        set(&mut closed, 2, 1, true);
        set(&mut closed, 2, 3, true);
        set(&mut closed, 1, 2, true);
        set(&mut closed, 3, 2, true);
        set(&mut closed, 2, 2, false);
        assert!(astar(&closed, (1, 1), (2, 2)).is_none());
    }

    #[test]
    fn the_distance_field_agrees_with_dijkstra_and_its_paths_are_valid() {
        let g = grid_from(&MAZE);
        let source = (0, 0);
        let field = DistanceField::new(&g, source);
        for r in 0..g.height {
            for c in 0..g.width {
                let d = field.distance((c, r));
                match dijkstra(&g, source, (c, r)) {
                    None => {
                        assert!(d.is_infinite() && field.path_to((c, r)).is_none());
                    }
                    Some(reference) => {
                        assert!(
                            (d - reference).abs() < 1e-9,
                            "({c}, {r}): {d} vs {reference}"
                        );
                        let path = field.path_to((c, r)).unwrap();
                        assert_eq!(path[0], source);
                        assert_eq!(*path.last().unwrap(), (c, r));
                        // Consecutive cells are legal moves whose costs add up to d.
                        let mut len = 0.0;
                        for w in path.windows(2) {
                            let (_, cost) = neighbours(&g, w[0])
                                .find(|(nb, _)| *nb == w[1])
                                .expect("a legal move");
                            len += cost;
                        }
                        assert!((len - d).abs() < 1e-9);
                    }
                }
            }
        }
        // A blocked source reaches nothing.
        let blocked = DistanceField::new(&g, (1, 6));
        assert!(blocked.distance((0, 0)).is_infinite());
    }

    #[test]
    fn a_goal_distance_with_a_horizon_answers_nearer_than_it_like_the_whole_field() {
        let g = grid_from(&MAZE);
        let goal = Point::new(0.5, 0.5);
        let full = GoalDistance::new(Arc::new(g.clone()), goal, 1, f64::INFINITY);
        let near = GoalDistance::new(Arc::new(g.clone()), goal, 1, 4.0);
        let mut inside = 0;
        for r in 0..g.height {
            for c in 0..g.width {
                let p = cell_center(&g, (c, r));
                let (a, b) = (full.at(p), near.at(p));
                assert_eq!(a < 4.0, b < 4.0, "({c}, {r}): {a} vs {b}");
                if a < 4.0 {
                    assert_eq!(a, b);
                    inside += 1;
                }
            }
        }
        assert!(inside > 3, "the horizon holds cells");
    }

    #[test]
    fn goal_distances_go_round_walls() {
        // A wall from the top down to row 1 between the goal (column 1) and column 3.
        let g = grid_from(&[".#...", ".#...", ".#...", "....."]);
        let d = GoalDistance::new(Arc::new(g.clone()), Point::new(0.5, 3.5), 1, f64::INFINITY);
        // In the plane (3.5, 3.5) is 3 m from the goal; round the wall's end, without
        // cutting its corner, it is 7 + √2.
        let behind = d.at(Point::new(3.5, 3.5));
        assert!(
            (behind - (7.0 + std::f64::consts::SQRT_2)).abs() < 1e-9,
            "{behind}"
        );
        assert!((d.at(Point::new(0.5, 0.5)) - 3.0).abs() < 1e-9);
        // A point on the wall counts from its nearest free cell.
        assert!(d.at(Point::new(1.5, 2.5)).is_finite());
        // A goal walled in beyond `snap` reaches nothing.
        let boxed = grid_from(&["###", "#.#", "###"]);
        let d = GoalDistance::new(Arc::new(boxed), Point::new(0.5, 0.5), 0, f64::INFINITY);
        assert!(d.at(Point::new(1.5, 1.5)).is_infinite());
    }

    #[test]
    fn reachable_cells_stop_at_walls() {
        let g = grid_from(&["..#..", "..#..", "..#.."]);
        let seen = reachable_cells(&g, &[(0, 0)]);
        for r in 0..3 {
            for c in 0..5 {
                assert_eq!(seen[r * 5 + c], c < 2, "cell ({c}, {r})");
            }
        }
        let both = reachable_cells(&g, &[(0, 0), (4, 2)]);
        assert_eq!(both.iter().filter(|&&b| b).count(), 12);
    }

    #[test]
    fn shortened_path_stays_free_and_is_not_longer() {
        let g = grid_from(&[
            "..........",
            "..........",
            "....##....",
            "....##....",
            "..........",
            "..........",
        ]);
        let (cells, _) = astar(&g, (0, 0), (9, 5)).unwrap();
        let pts: Vec<Point> = cells
            .iter()
            .map(|&(c, r)| Point::new(c as f64 + 0.5, r as f64 + 0.5))
            .collect();
        let short = shorten(&g, &pts);
        assert!(polyline_length(&short) <= polyline_length(&pts) + 1e-9);
        assert!(short.len() < pts.len());
        for w in short.windows(2) {
            assert!(grid_line_is_free(&g, w[0], w[1]));
        }
    }

    #[test]
    fn the_bucketed_open_set_pops_as_one_heap() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (mut set, mut heap) = (OpenSet::default(), BinaryHeap::new());
        for round in 0..3 {
            set.clear();
            heap.clear();
            let mut last = 0.0_f64;
            for k in 0..4000 {
                // Keys at or above the last popped, some a rounding below it, with ties.
                let f = match rng.random_range(0..10) {
                    0 => (last - 1e-13).max(0.0),
                    1 => last,
                    _ => last + rng.random_range(0.0..3.0_f64).floor() * 0.5,
                };
                let e = Open {
                    f,
                    g: rng.random_range(0..4) as f64,
                    idx: rng.random_range(0..50),
                };
                set.push(e);
                heap.push(e);
                if k % 3 == round {
                    let (a, b) = (set.pop(), heap.pop());
                    assert!(a == b, "pop {k}");
                    last = a.map_or(last, |e| e.f);
                }
            }
            while let Some(b) = heap.pop() {
                assert!(set.pop() == Some(b));
            }
            assert!(set.pop().is_none());
        }
    }

    #[test]
    fn stretches_of_a_line_answer_as_sampling_every_point() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (w, h) = (60, 40);
        let mut g = OccupancyGrid {
            width: w,
            height: h,
            resolution_m: 0.1,
            origin: Point::new(-1.0, 2.0),
            occupied: vec![false; w * h],
        };
        // Walls and scattered cells, so that lines pass free boxes, graze walls and cross
        // them.
        for c in 10..50 {
            g.occupied[20 * w + c] = true;
        }
        for _ in 0..60 {
            let k = rng.random_range(0..w * h);
            g.occupied[k] = true;
        }
        let corner = |rng: &mut rand::rngs::StdRng| {
            Point::new(
                -1.05 + 6.1 * rng.random::<f64>(),
                1.95 + 4.1 * rng.random::<f64>(),
            )
        };
        let points: Vec<Point> = (0..40).map(|_| corner(&mut rng)).collect();
        let boxes = FreeBoxes::around(&g, &points);
        let (mut free, mut blocked) = (0, 0);
        for a in &points {
            for b in &points {
                let exact = grid_line_is_free(&g, *a, *b);
                assert_eq!(boxes.line_is_free(&g, *a, *b), exact, "{a} – {b}");
                if exact {
                    free += 1;
                } else {
                    blocked += 1;
                }
            }
        }
        assert!(
            free > 100 && blocked > 100,
            "{free} free, {blocked} blocked"
        );
    }
}
