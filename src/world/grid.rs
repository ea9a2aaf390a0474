//! Occupancy grids and their queries: exact cell traversal (Amanatides–Woo) and
//! disk/capsule tests.
//!
//! Work is done in grid units `u = (p − origin) / resolution`, where cell (c, r) is the
//! closed square `[c, c+1] × [r, r+1]`.
//!
//! [`obstacles_between`] walks the cells the link passes through, in order, and counts each
//! maximal run of blocked cells as one obstacle. Touching counts, as for walls: where the
//! link passes exactly through a cell corner, the two cells that only touch that corner are
//! part of the sequence (so a diagonal wall of corner-connected cells cannot be slipped
//! through, and two blocked cells meeting at the corner form one run); a link running exactly
//! along a grid line sees the cells on both sides. Boundary crossings are compared exactly
//! in the form `n_x · |d_y|` vs `n_y · |d_x|`, recomputed from the start point at every step,
//! so no error accumulates along long links.

use crate::Point;

use super::bounds::Bounds;

/// An occupancy grid in the world frame. Cell (col, row) with row 0 at the *bottom*
/// (lowest y); cell (c, r) covers `[origin.x + c·res, origin.x + (c+1)·res) × [origin.y +
/// r·res, ...)`.
#[derive(Clone, Debug)]
pub struct OccupancyGrid {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell edge, metres.
    pub resolution_m: f64,
    /// World position of the lower-left corner of cell (0, 0).
    pub origin: Point,
    /// Row-major, row 0 at the bottom: `true` = obstacle.
    pub occupied: Vec<bool>,
}

impl OccupancyGrid {
    /// An all-free grid.
    pub fn new(width: usize, height: usize, resolution_m: f64, origin: Point) -> Self {
        OccupancyGrid {
            width,
            height,
            resolution_m,
            origin,
            occupied: vec![false; width * height],
        }
    }
    /// Whether cell (col, row) is blocked; cells outside the grid are free.
    pub fn is_occupied(&self, col: usize, row: usize) -> bool {
        col < self.width && row < self.height && self.occupied[row * self.width + col]
    }
    /// Sets cell (col, row); panics outside the grid.
    pub fn set(&mut self, col: usize, row: usize, blocked: bool) {
        assert!(
            col < self.width && row < self.height,
            "cell outside the grid"
        );
        self.occupied[row * self.width + col] = blocked;
    }
    /// The cell containing `p`, if inside the grid.
    pub fn cell_of(&self, p: Point) -> Option<(usize, usize)> {
        let u = (p.x - self.origin.x) / self.resolution_m;
        let v = (p.y - self.origin.y) / self.resolution_m;
        (u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64)
            .then_some((u as usize, v as usize))
    }
    /// True when `p` lies in a free cell (false outside the grid).
    pub fn is_free_at(&self, p: Point) -> bool {
        self.cell_of(p)
            .is_some_and(|(c, r)| !self.occupied[r * self.width + c])
    }
    /// World position of the centre of cell (col, row).
    pub fn cell_center(&self, col: usize, row: usize) -> Point {
        Point::new(
            self.origin.x + (col as f64 + 0.5) * self.resolution_m,
            self.origin.y + (row as f64 + 0.5) * self.resolution_m,
        )
    }
    /// The rectangle the grid covers.
    pub fn bounds(&self) -> Bounds {
        Bounds {
            min: self.origin,
            max: Point::new(
                self.origin.x + self.width as f64 * self.resolution_m,
                self.origin.y + self.height as f64 * self.resolution_m,
            ),
        }
    }
    /// Number of blocked cells.
    pub fn occupied_count(&self) -> usize {
        self.occupied.iter().filter(|&&b| b).count()
    }
}

#[inline(always)]
fn occ(g: &OccupancyGrid, c: i64, r: i64) -> bool {
    c >= 0
        && r >= 0
        && (c as usize) < g.width
        && (r as usize) < g.height
        && g.occupied[r as usize * g.width + c as usize]
}

/// Liang–Barsky clip of p + t·d, t ∈ [0, 1], to the box [0, w] × [0, h].
#[inline(always)]
fn clip(p: (f64, f64), d: (f64, f64), w: f64, h: f64) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pk, dk, hi) in [(p.0, d.0, w), (p.1, d.1, h)] {
        if dk == 0.0 {
            if pk < 0.0 || pk > hi {
                return None;
            }
        } else {
            let (a, b) = ((0.0 - pk) / dk, (hi - pk) / dk);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The cell a line starting at `u` and moving with sign `s` enters.
#[inline(always)]
fn start_cell(u: f64, s: i64) -> i64 {
    let f = u.floor();
    if s < 0 && f == u {
        f as i64 - 1
    } else {
        f as i64
    }
}

/// Counts maximal runs of `true` in a sequence.
#[derive(Default)]
struct Runs {
    count: u32,
    in_run: bool,
}

impl Runs {
    #[inline(always)]
    fn visit(&mut self, blocked: bool) {
        if blocked && !self.in_run {
            self.count += 1;
        }
        self.in_run = blocked;
    }
}

/// Number of maximal runs of blocked cells the closed link a–b passes through.
pub(crate) fn obstacles_between(g: &OccupancyGrid, a: Point, b: Point) -> u32 {
    let inv = 1.0 / g.resolution_m;
    let pa = ((a.x - g.origin.x) * inv, (a.y - g.origin.y) * inv);
    let pb = ((b.x - g.origin.x) * inv, (b.y - g.origin.y) * inv);
    let d = (pb.0 - pa.0, pb.1 - pa.1);
    let (w, h) = (g.width as f64, g.height as f64);
    let Some((t0, t1)) = clip(pa, d, w, h) else {
        return 0;
    };
    // Start and end of the clipped link; clamp rounding back into the box.
    let ux = (pa.0 + d.0 * t0).clamp(0.0, w);
    let uy = (pa.1 + d.1 * t0).clamp(0.0, h);
    let (ex, ey) = (pa.0 + d.0 * t1, pa.1 + d.1 * t1);
    let (dx, dy) = (ex - ux, ey - uy);
    let sx: i64 = if dx > 0.0 { 1 } else { -1 };
    let sy: i64 = if dy > 0.0 { 1 } else { -1 };
    let (adx, ady) = (dx.abs(), dy.abs());

    let mut runs = Runs::default();

    // Links along a grid line see the cells on both sides of it.
    if ady == 0.0 || adx == 0.0 {
        let horizontal = ady == 0.0;
        let (along, across, d_along, s_along) = if horizontal {
            (ux, uy, adx, sx)
        } else {
            (uy, ux, ady, sy)
        };
        let on_line = across.floor() == across;
        let k = across.floor() as i64;
        let (k0, k1) = if on_line { (k - 1, k) } else { (k, k) };
        let cell = |i: i64| {
            if horizontal {
                occ(g, i, k0) || occ(g, i, k1)
            } else {
                occ(g, k0, i) || occ(g, k1, i)
            }
        };
        let mut i = start_cell(along, s_along);
        runs.visit(cell(i));
        loop {
            let bound = if s_along > 0 {
                (i + 1) as f64
            } else {
                i as f64
            };
            if (bound - along).abs() >= d_along {
                break;
            }
            i += s_along;
            runs.visit(cell(i));
        }
        return runs.count;
    }

    let mut cx = start_cell(ux, sx).clamp(0, g.width as i64 - 1);
    let mut cy = start_cell(uy, sy).clamp(0, g.height as i64 - 1);
    runs.visit(occ(g, cx, cy));
    loop {
        let nx = (if sx > 0 { (cx + 1) as f64 } else { cx as f64 } - ux).abs();
        let ny = (if sy > 0 { (cy + 1) as f64 } else { cy as f64 } - uy).abs();
        // Crossing parameters tx = nx/adx and ty = ny/ady, compared without division.
        let kx = nx * ady;
        let ky = ny * adx;
        if kx == ky {
            // Through a corner; stop if it lies at or beyond the end.
            if nx >= adx {
                break;
            }
            let side = occ(g, cx + sx, cy) || occ(g, cx, cy + sy);
            cx += sx;
            cy += sy;
            let next = occ(g, cx, cy);
            // The corner point is blocked when any of its four cells is.
            runs.visit(side || next || runs.in_run);
            runs.visit(next);
        } else if kx < ky {
            if nx >= adx {
                break;
            }
            cx += sx;
            runs.visit(occ(g, cx, cy));
        } else {
            if ny >= ady {
                break;
            }
            cy += sy;
            runs.visit(occ(g, cx, cy));
        }
        if cx < 0 || cy < 0 || cx >= g.width as i64 || cy >= g.height as i64 {
            break;
        }
    }
    runs.count
}

/// Squared distance from point p to the closed square [x0, x0+1] × [y0, y0+1] (grid units).
#[inline(always)]
fn point_cell_dist2(p: (f64, f64), c: i64, r: i64) -> f64 {
    let gx = (c as f64 - p.0).max(p.0 - (c + 1) as f64).max(0.0);
    let gy = (r as f64 - p.1).max(p.1 - (r + 1) as f64).max(0.0);
    gx * gx + gy * gy
}

/// Squared distance from the segment p–q to the closed unit square of cell (c, r).
#[inline(always)]
fn segment_cell_dist2(p: (f64, f64), q: (f64, f64), c: i64, r: i64) -> f64 {
    let (x0, y0) = (c as f64, r as f64);
    let d = (q.0 - p.0, q.1 - p.1);
    let moved = (p.0 - x0, p.1 - y0);
    if clip(moved, d, 1.0, 1.0).is_some() {
        return 0.0;
    }
    let mut best = point_cell_dist2(p, c, r).min(point_cell_dist2(q, c, r));
    let len2 = d.0 * d.0 + d.1 * d.1;
    for (kx, ky) in [
        (x0, y0),
        (x0 + 1.0, y0),
        (x0, y0 + 1.0),
        (x0 + 1.0, y0 + 1.0),
    ] {
        let t = if len2 > 0.0 {
            (((kx - p.0) * d.0 + (ky - p.1) * d.1) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (ex, ey) = (p.0 + d.0 * t - kx, p.1 + d.1 * t - ky);
        best = best.min(ex * ex + ey * ey);
    }
    best
}

/// True when no blocked cell is within `radius_m` of `center` (bounds are checked by the
/// caller).
pub(crate) fn disk_is_free(g: &OccupancyGrid, center: Point, radius_m: f64) -> bool {
    capsule_is_free(g, center, center, radius_m)
}

/// True when no blocked cell is within `radius_m` of the segment a–b. Visits, row by row,
/// only the cells whose band can meet the capsule; exact distance tests on blocked ones.
pub(crate) fn capsule_is_free(g: &OccupancyGrid, a: Point, b: Point, radius_m: f64) -> bool {
    let inv = 1.0 / g.resolution_m;
    let p = ((a.x - g.origin.x) * inv, (a.y - g.origin.y) * inv);
    let q = ((b.x - g.origin.x) * inv, (b.y - g.origin.y) * inv);
    let r = radius_m * inv;
    let r2 = r * r;
    let (w, h) = (g.width as i64, g.height as i64);
    let row0 = ((p.1.min(q.1) - r).floor() as i64).max(0);
    let row1 = ((p.1.max(q.1) + r).floor() as i64).min(h - 1);
    let dy = q.1 - p.1;
    for row in row0..=row1 {
        // x-range of the segment within the band [row - r, row + 1 + r].
        let (ylo, yhi) = (row as f64 - r, (row + 1) as f64 + r);
        let (xlo, xhi) = if dy == 0.0 {
            (p.0.min(q.0), p.0.max(q.0))
        } else {
            let ta = ((ylo - p.1) / dy).clamp(0.0, 1.0);
            let tb = ((yhi - p.1) / dy).clamp(0.0, 1.0);
            let xa = p.0 + (q.0 - p.0) * ta;
            let xb = p.0 + (q.0 - p.0) * tb;
            (xa.min(xb), xa.max(xb))
        };
        let c0 = ((xlo - r).floor() as i64).max(0);
        let c1 = ((xhi + r).floor() as i64).min(w - 1);
        if c0 > c1 {
            continue;
        }
        let base = row as usize * g.width;
        let cells = &g.occupied[base + c0 as usize..=base + c1 as usize];
        for (i, &blocked) in cells.iter().enumerate() {
            if blocked && segment_cell_dist2(p, q, c0 + i as i64, row) <= r2 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_cell_follows_the_direction() {
        assert_eq!(start_cell(2.5, 1), 2);
        assert_eq!(start_cell(2.0, 1), 2);
        assert_eq!(start_cell(2.0, -1), 1);
        assert_eq!(start_cell(2.5, -1), 2);
    }

    #[test]
    fn clip_to_the_grid_box() {
        assert_eq!(clip((-1.0, 1.0), (4.0, 0.0), 2.0, 2.0), Some((0.25, 0.75)));
        assert_eq!(clip((-1.0, 3.0), (4.0, 0.0), 2.0, 2.0), None);
        assert_eq!(clip((0.5, 0.5), (0.0, 0.0), 2.0, 2.0), Some((0.0, 1.0)));
    }

    #[test]
    fn cell_distances() {
        assert_eq!(point_cell_dist2((0.5, 0.5), 0, 0), 0.0);
        assert_eq!(point_cell_dist2((3.0, 0.5), 0, 0), 4.0);
        assert_eq!(segment_cell_dist2((-1.0, 0.5), (3.0, 0.5), 1, 0), 0.0);
        assert_eq!(segment_cell_dist2((-1.0, 3.0), (3.0, 3.0), 1, 0), 4.0);
    }
}
