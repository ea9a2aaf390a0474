//! The chain map: the grid and the base's distance field that chain configurations are
//! built on, and the relay slots of a chain along a path γ.

use std::sync::Arc;

use crate::Point;
use crate::planner::grid::{self, Cell, DistanceField};
use crate::planner::polyline;
use crate::world::OccupancyGrid;

/// Gap between neighbouring relays' disks when a chain must be packed, metres.
pub const PACK_GAP_M: f64 = 0.3;

/// The chain map of the route a subtask's chain takes, and the route's index among the
/// routes to its goal (0 = the shortest).
pub type TakenRoute = (Arc<ChainMap>, usize);

/// The grid and the base's distance field the chain configurations are built on.
#[derive(Clone, Debug)]
pub struct ChainMap {
    pub(super) grid: OccupancyGrid,
    field: DistanceField,
    pub(super) base: Point,
    base_cell: Cell,
}

impl ChainMap {
    /// Dijkstra from `base` over `grid`; `None` when no free cell is within `snap` cells
    /// of the base.
    pub fn new(grid: OccupancyGrid, base: Point, snap: usize) -> Option<Self> {
        let base_cell = grid::nearest_free_cell(&grid, grid::cell_of(&grid, base), snap)?;
        let field = DistanceField::new(&grid, base_cell);
        Some(Self {
            grid,
            field,
            base,
            base_cell,
        })
    }

    /// The same grid and base with a field that steers around `avoid`: a cell within
    /// `within_m` of one of these paths costs `factor` times as much to cross, so the
    /// shortest paths take another corridor wherever one exists that is not more than
    /// `factor` times as long, and share only what they must (the ends).
    pub fn avoiding(&self, avoid: &[Vec<Point>], within_m: f64, factor: f64) -> Self {
        let g = &self.grid;
        let weight: Vec<f64> = (0..g.width * g.height)
            .map(|k| {
                let p = grid::cell_center(g, (k % g.width, k / g.width));
                let near = avoid
                    .iter()
                    .any(|path| polyline::distance_to_polyline(path, p) <= within_m);
                if near { factor } else { 1.0 }
            })
            .collect();
        Self {
            grid: self.grid.clone(),
            field: DistanceField::weighted(g, self.base_cell, Some(&weight)),
            base: self.base,
            base_cell: self.base_cell,
        }
    }

    /// C(q) before refinement, for a team of `n` with the leader (0-based) at `q`: the
    /// relays in index order on γ(q), one at each corner when they suffice and fit,
    /// otherwise at equal (or packed) links; a relay that does not fit stands at the base.
    /// `None` when q is unreachable.
    pub fn chain_at(
        &self,
        q: Point,
        n: usize,
        leader: usize,
        min_spacing_m: f64,
        snap: usize,
    ) -> Option<Vec<Point>> {
        let gamma = self.path_from_base(q, snap)?;
        let mut slots = rank_slots(&gamma, n, min_spacing_m).into_iter();
        Some(
            (0..n)
                .map(|i| {
                    if i == leader {
                        q
                    } else {
                        slots.next().flatten().unwrap_or(self.base)
                    }
                })
                .collect(),
        )
    }

    /// The grid.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// γ(q): the shortest path from the base to `q`, string-pulled, base first and `q`
    /// last; `None` when q's cell (snapped within `snap` cells) is unreachable.
    pub fn path_from_base(&self, q: Point, snap: usize) -> Option<Vec<Point>> {
        let cell = grid::nearest_free_cell(&self.grid, grid::cell_of(&self.grid, q), snap)?;
        let cells = self.field.path_to(cell)?;
        debug_assert_eq!(cells.first(), Some(&self.base_cell));
        let mut pts: Vec<Point> = cells
            .iter()
            .map(|&c| grid::cell_center(&self.grid, c))
            .collect();
        pts = grid::shorten(&self.grid, &pts);
        pts[0] = self.base;
        *pts.last_mut().expect("non-empty") = q;
        pts.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
        Some(pts)
    }
}

/// The slot of the relay of rank `r` (1..n−1) of a team of `n` on γ, or `None` when a
/// packed chain has no room for it (it then holds its start position).
pub(super) fn slot_of_rank(
    gamma: &[Point],
    r: usize,
    n: usize,
    min_spacing_m: f64,
) -> Option<Point> {
    let len = polyline::polyline_length(gamma);
    let spacing = len / n as f64;
    let s = if spacing >= min_spacing_m {
        r as f64 * spacing
    } else {
        len - (n - r) as f64 * min_spacing_m
    };
    (s >= 0.0).then(|| polyline::point_at(gamma, s))
}

/// The slots of ranks 1..n−1 of a team of `n` on γ: a relay at every corner when there
/// are enough relays and room for them, otherwise equal (or packed) links; `None` for a
/// rank a packed chain has no room for.
pub(super) fn rank_slots(gamma: &[Point], n: usize, min_spacing_m: f64) -> Vec<Option<Point>> {
    let len = polyline::polyline_length(gamma);
    let corners = (len / n as f64 >= min_spacing_m)
        .then(|| corner_slots(gamma, n - 1, min_spacing_m))
        .flatten();
    (1..n)
        .map(|r| match &corners {
            Some(c) => Some(c[r - 1]),
            None => slot_of_rank(gamma, r, n, min_spacing_m),
        })
        .collect()
}

/// Relay slots on γ that keep every hop in line of sight: one relay at each interior
/// vertex of γ (γ is string-pulled, so consecutive vertices see each other), the others
/// spread over γ's straight pieces so that the longest hop is as short as possible
/// (greedy, which is optimal for this min-max split). Vertices closer than `min_gap_m` to
/// the previous one (string pulling on cells leaves such pairs at corners) are merged, so
/// no two relays share a corner. Returns the `m` slots in order from the base, or `None`
/// when γ has more corners than there are relays.
pub fn corner_slots(gamma: &[Point], m: usize, min_gap_m: f64) -> Option<Vec<Point>> {
    let mut merged: Vec<Point> = Vec::with_capacity(gamma.len());
    for (k, &p) in gamma.iter().enumerate() {
        let last = k + 1 == gamma.len();
        match merged.last() {
            Some(&prev) if (p - prev).norm() < min_gap_m => {
                if last {
                    // Keep the exact end; drop the corner before it (never the base).
                    if merged.len() > 1 {
                        merged.pop();
                    }
                    merged.push(p);
                }
            }
            _ => merged.push(p),
        }
    }
    let gamma = &merged[..];
    let pieces: Vec<f64> = gamma.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let corners = pieces.len().saturating_sub(1);
    if corners > m || pieces.is_empty() {
        return None;
    }
    // Relays strictly inside piece k; a piece with c of them has hops of len/(c+1).
    let mut inside = vec![0usize; pieces.len()];
    for _ in 0..m - corners {
        let k = (0..pieces.len())
            .max_by(|&a, &b| {
                let ha = pieces[a] / (inside[a] + 1) as f64;
                let hb = pieces[b] / (inside[b] + 1) as f64;
                // Ties to the piece nearer the base, deterministically.
                ha.total_cmp(&hb).then(b.cmp(&a))
            })
            .expect("non-empty");
        inside[k] += 1;
    }
    let mut out = Vec::with_capacity(m);
    for (k, w) in gamma.windows(2).enumerate() {
        let c = inside[k];
        for j in 1..=c {
            out.push(w[0] + (w[1] - w[0]) * (j as f64 / (c + 1) as f64));
        }
        if k + 1 < pieces.len() {
            out.push(w[1]);
        }
    }
    Some(out)
}
