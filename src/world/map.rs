//! Maps: vector walls (parry2d) or ROS occupancy grids, and their geometry queries.
//!
//! The obstacle set `Y_obs` of the workspace `Y` is either a set of wall polylines (zero
//! thickness) or an occupancy grid. The queries the radio model and planner use:
//!
//! - [`Map::obstacles_between`]: the number of obstacles a straight link crosses, which sets
//!   the shadowing `W` of eq. (4). Walls: every wall segment touched counts once, a crossing
//!   through a vertex shared by two segments of one polyline once. Grids: every maximal run
//!   of blocked cells along the exact cell traversal counts once. Touching counts in both.
//! - [`Map::disk_is_free`] / [`Map::capsule_is_free`]: a robot disk (or the disk swept along
//!   a straight motion) lies inside the bounds and keeps a positive distance from every
//!   obstacle. The swept test is exact, so a motion cannot tunnel through a thin wall or a
//!   one-cell obstacle.
//! - [`Map::rasterize`]: a conservative grid for graph search.
//!
//! All queries allocate nothing.

use crate::Point;
use crate::radio::LinkGeometry;

use super::bounds::Bounds;
use super::grid::{self, OccupancyGrid};
use super::walls::{WallMap, point_segment_dist2};

/// Bad input to the in-code map constructors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    /// A coordinate or size is NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// The bounds are empty or inverted.
    #[error("bounds must have min < max in x and y")]
    EmptyBounds,
    /// A polyline has fewer than two points.
    #[error("wall polyline {0} has fewer than two points")]
    ShortPolyline(usize),
    /// Grid data does not match its size.
    #[error("grid has {cells} cells but width × height = {expected}")]
    GridSize {
        /// Cells given.
        cells: usize,
        /// width × height.
        expected: usize,
    },
    /// Resolution not positive.
    #[error("resolution must be positive")]
    Resolution,
}

#[derive(Clone, Debug)]
enum MapKind {
    Walls(WallMap),
    Grid(OccupancyGrid),
}

/// The obstacle map.
#[derive(Clone, Debug)]
pub struct Map {
    kind: MapKind,
    bounds: Bounds,
}

impl Map {
    /// A vector map from wall polylines (metres) and workspace bounds. Consecutive
    /// duplicate points are dropped; a polyline whose last point equals its first is closed.
    pub fn from_walls(polylines: Vec<Vec<Point>>, bounds: Bounds) -> Result<Map, MapError> {
        let finite = |p: &Point| p.x.is_finite() && p.y.is_finite();
        if !finite(&bounds.min) || !finite(&bounds.max) {
            return Err(MapError::NotFinite("bounds"));
        }
        if bounds.min.x >= bounds.max.x || bounds.min.y >= bounds.max.y {
            return Err(MapError::EmptyBounds);
        }
        for (i, line) in polylines.iter().enumerate() {
            if line.len() < 2 {
                return Err(MapError::ShortPolyline(i));
            }
            if !line.iter().all(finite) {
                return Err(MapError::NotFinite("wall point"));
            }
        }
        Ok(Map {
            kind: MapKind::Walls(WallMap::new(&polylines)),
            bounds,
        })
    }

    /// A grid map; the bounds are the grid's rectangle.
    pub fn from_grid(grid: OccupancyGrid) -> Result<Map, MapError> {
        if !(grid.resolution_m.is_finite()
            && grid.origin.x.is_finite()
            && grid.origin.y.is_finite())
        {
            return Err(MapError::NotFinite("grid origin or resolution"));
        }
        if grid.resolution_m <= 0.0 {
            return Err(MapError::Resolution);
        }
        if grid.occupied.len() != grid.width * grid.height {
            return Err(MapError::GridSize {
                cells: grid.occupied.len(),
                expected: grid.width * grid.height,
            });
        }
        if grid.width == 0 || grid.height == 0 {
            return Err(MapError::EmptyBounds);
        }
        let bounds = grid.bounds();
        Ok(Map {
            kind: MapKind::Grid(grid),
            bounds,
        })
    }

    /// Workspace bounds.
    pub fn bounds(&self) -> Bounds {
        self.bounds
    }

    /// Number of obstacles the straight link a–b crosses (0 = line of sight).
    #[inline]
    pub fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        match &self.kind {
            MapKind::Walls(w) => w.obstacles_between(a, b),
            MapKind::Grid(g) => grid::obstacles_between(g, a, b),
        }
    }

    /// The same count as [`Map::obstacles_between`] by brute force over all wall segments
    /// (a reference for tests and benchmarks; grids use the traversal).
    #[doc(hidden)]
    pub fn obstacles_between_brute(&self, a: Point, b: Point) -> u32 {
        match &self.kind {
            MapKind::Walls(w) => w.obstacles_between_brute(a, b),
            MapKind::Grid(g) => grid::obstacles_between(g, a, b),
        }
    }

    /// True when the closed disk lies inside the bounds and touches no obstacle (every
    /// obstacle is farther than `radius_m` from `center`).
    #[inline]
    pub fn disk_is_free(&self, center: Point, radius_m: f64) -> bool {
        if !self.bounds.contains_disk(center, radius_m) {
            return false;
        }
        match &self.kind {
            MapKind::Walls(w) => w.disk_is_free(center, radius_m),
            MapKind::Grid(g) => grid::disk_is_free(g, center, radius_m),
        }
    }

    /// True when the disk swept from `a` to `b` (a capsule) is free.
    #[inline]
    pub fn capsule_is_free(&self, a: Point, b: Point, radius_m: f64) -> bool {
        // The bounds are convex: both end disks inside means the capsule is inside.
        if !self.bounds.contains_disk(a, radius_m) || !self.bounds.contains_disk(b, radius_m) {
            return false;
        }
        match &self.kind {
            MapKind::Walls(w) => w.capsule_is_free(a, b, radius_m),
            MapKind::Grid(g) => grid::capsule_is_free(g, a, b, radius_m),
        }
    }

    /// Wall segments, for vector maps.
    pub fn walls(&self) -> Option<&[[Point; 2]]> {
        match &self.kind {
            MapKind::Walls(w) => Some(w.segments()),
            MapKind::Grid(_) => None,
        }
    }

    /// This map with a square obstacle of half-side `half_m` centred at `center` added
    /// (as a closed wall polyline, or as occupied cells): a robot that stopped for good.
    pub fn with_box(&self, center: Point, half_m: f64) -> Map {
        let corner = |dx: f64, dy: f64| Point::new(center.x + dx * half_m, center.y + dy * half_m);
        let square = vec![
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
            corner(-1.0, -1.0),
        ];
        let kind = match &self.kind {
            MapKind::Walls(w) => {
                let mut lines: Vec<Vec<Point>> =
                    w.segments().iter().map(|[a, b]| vec![*a, *b]).collect();
                lines.push(square);
                MapKind::Walls(WallMap::new(&lines))
            }
            MapKind::Grid(g) => {
                let mut g = g.clone();
                let r = g.resolution_m;
                let (lo, hi) = (corner(-1.0, -1.0), corner(1.0, 1.0));
                let mut y = lo.y;
                while y <= hi.y + r {
                    let mut x = lo.x;
                    while x <= hi.x + r {
                        let p = Point::new(x.min(hi.x), y.min(hi.y));
                        if let Some((col, row)) = g.cell_of(p) {
                            g.set(col, row, true);
                        }
                        x += r;
                    }
                    y += r;
                }
                MapKind::Grid(g)
            }
        };
        Map {
            kind,
            bounds: self.bounds,
        }
    }

    /// The grid, for occupancy maps.
    pub fn grid(&self) -> Option<&OccupancyGrid> {
        match &self.kind {
            MapKind::Walls(_) => None,
            MapKind::Grid(g) => Some(g),
        }
    }

    /// A grid of the map at `resolution_m` with obstacles inflated by `inflate_m` (for A*).
    ///
    /// The grid starts at the bounds' lower-left corner and covers them (the last row and
    /// column may stick out). It is conservative: a cell is blocked when any point of its
    /// closed square is within `inflate_m` of an obstacle, or when the square grown by
    /// `inflate_m` leaves the bounds. So every point of a free cell is a free position for
    /// a disk of radius `inflate_m`, and so is the straight motion between the centres of
    /// two free cells that share an edge.
    ///
    /// # Panics
    /// When `resolution_m` is not positive or `inflate_m` is negative.
    pub fn rasterize(&self, resolution_m: f64, inflate_m: f64) -> OccupancyGrid {
        assert!(
            resolution_m > 0.0 && resolution_m.is_finite(),
            "resolution must be positive"
        );
        assert!(
            inflate_m >= 0.0 && inflate_m.is_finite(),
            "inflation must be non-negative"
        );
        let b = self.bounds;
        let width = ((b.width() / resolution_m).ceil() as usize).max(1);
        let height = ((b.height() / resolution_m).ceil() as usize).max(1);
        let mut out = OccupancyGrid::new(width, height, resolution_m, b.min);
        let res = resolution_m;
        let cell_lo = |i: usize, o: f64| o + i as f64 * res;
        // The bounds, as obstacles for disks of radius inflate_m (with a rounding margin,
        // so that cells ending on the bounds stay free at zero inflation).
        let eps = 1e-9
            * (1.0
                + b.min
                    .x
                    .abs()
                    .max(b.max.x.abs())
                    .max(b.min.y.abs())
                    .max(b.max.y.abs()));
        for row in 0..height {
            for col in 0..width {
                let (x0, y0) = (cell_lo(col, b.min.x), cell_lo(row, b.min.y));
                if x0 - inflate_m < b.min.x - eps
                    || x0 + res + inflate_m > b.max.x + eps
                    || y0 - inflate_m < b.min.y - eps
                    || y0 + res + inflate_m > b.max.y + eps
                {
                    out.occupied[row * width + col] = true;
                }
            }
        }
        let range = |lo: f64, hi: f64, o: f64, n: usize| {
            let i0 = ((lo - o) / res).floor().max(0.0) as usize;
            let i1 = (((hi - o) / res).floor().max(0.0) as usize).min(n - 1);
            (i0, i1)
        };
        let r2 = inflate_m * inflate_m;
        match &self.kind {
            MapKind::Walls(w) => {
                for &[u, v] in w.segments() {
                    let (c0, c1) = range(
                        u.x.min(v.x) - inflate_m,
                        u.x.max(v.x) + inflate_m,
                        b.min.x,
                        width,
                    );
                    let (r0, r1) = range(
                        u.y.min(v.y) - inflate_m,
                        u.y.max(v.y) + inflate_m,
                        b.min.y,
                        height,
                    );
                    for row in r0..=r1 {
                        for col in c0..=c1 {
                            // A cell already blocked needs no more distance tests.
                            let k = row * width + col;
                            if out.occupied[k] {
                                continue;
                            }
                            let lo = Point::new(cell_lo(col, b.min.x), cell_lo(row, b.min.y));
                            if segment_square_dist2(u, v, lo, res) <= r2 {
                                out.occupied[k] = true;
                            }
                        }
                    }
                }
            }
            MapKind::Grid(g) => {
                let gr = g.resolution_m;
                for srow in 0..g.height {
                    for scol in 0..g.width {
                        if !g.occupied[srow * g.width + scol] {
                            continue;
                        }
                        let sx0 = g.origin.x + scol as f64 * gr;
                        let sy0 = g.origin.y + srow as f64 * gr;
                        let (c0, c1) = range(sx0 - inflate_m, sx0 + gr + inflate_m, b.min.x, width);
                        let (r0, r1) =
                            range(sy0 - inflate_m, sy0 + gr + inflate_m, b.min.y, height);
                        for row in r0..=r1 {
                            let y0 = cell_lo(row, b.min.y);
                            let gy = (y0 - (sy0 + gr)).max(sy0 - (y0 + res)).max(0.0);
                            for col in c0..=c1 {
                                if out.occupied[row * width + col] {
                                    continue;
                                }
                                let x0 = cell_lo(col, b.min.x);
                                let gx = (x0 - (sx0 + gr)).max(sx0 - (x0 + res)).max(0.0);
                                // Touching squares (gap 0) block even at zero inflation;
                                // exclude mere shared edges of neighbours at zero inflation.
                                let overlap = gx * gx + gy * gy <= r2
                                    && (inflate_m > 0.0
                                        || overlaps(x0, res, sx0, gr)
                                            && overlaps(y0, res, sy0, gr));
                                if overlap {
                                    out.occupied[row * width + col] = true;
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// True when the open intervals [a, a+la] and [b, b+lb] overlap.
fn overlaps(a: f64, la: f64, b: f64, lb: f64) -> bool {
    a < b + lb && b < a + la
}

/// Squared distance from segment u–v to the closed square [lo, lo + side]².
fn segment_square_dist2(u: Point, v: Point, lo: Point, side: f64) -> f64 {
    let corners = [
        lo,
        Point::new(lo.x + side, lo.y),
        Point::new(lo.x + side, lo.y + side),
        Point::new(lo.x, lo.y + side),
    ];
    // Segment inside or crossing the square.
    let inside = |p: Point| p.x >= lo.x && p.x <= lo.x + side && p.y >= lo.y && p.y <= lo.y + side;
    if inside(u) || inside(v) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for k in 0..4 {
        let (p, q) = (corners[k], corners[(k + 1) % 4]);
        best = best.min(super::walls::segment_segment_dist2(u, v, p, q));
        if best == 0.0 {
            return 0.0;
        }
    }
    best.min(point_segment_dist2(corners[0], u, v))
}

/// The radio's view of the map: the obstacles a link crosses set its shadowing (eq. 4).
impl LinkGeometry for Map {
    #[inline]
    fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        Map::obstacles_between(self, a, b)
    }
}
