//! Geometry turned into drawable primitives: capsule outlines of the enlarged goal regions,
//! and the occupancy grid as an RGBA image with the outline of its occupied cells.

use crate::Point;
use crate::world::OccupancyGrid;

/// Segments of a half circle in a capsule outline.
const ARC_SEGMENTS: usize = 12;

/// The outline of the set of points within `radius_m` of the segment a–b (a capsule), as
/// one closed strip. A zero-length segment gives a circle.
pub fn capsule_outline(a: Point, b: Point, radius_m: f64) -> Vec<[f32; 2]> {
    let d = b - a;
    let len = d.norm();
    // Direction of the segment; any direction for a point.
    let angle = if len > 1e-12 { d.y.atan2(d.x) } else { 0.0 };
    let mut strip = Vec::with_capacity(2 * ARC_SEGMENTS + 3);
    // Half circle around b from angle − π/2 to angle + π/2, then around a from angle + π/2
    // to angle + 3π/2; the straight sides join the arcs.
    for (center, start) in [
        (b, angle - std::f64::consts::FRAC_PI_2),
        (a, angle + std::f64::consts::FRAC_PI_2),
    ] {
        for k in 0..=ARC_SEGMENTS {
            let phi = start + std::f64::consts::PI * k as f64 / ARC_SEGMENTS as f64;
            strip.push(xy(
                center + radius_m * nalgebra::Vector2::new(phi.cos(), phi.sin())
            ));
        }
    }
    strip.push(strip[0]);
    strip
}

/// The outline of a region around a polyline: one capsule per segment (a single point
/// gives one circle).
pub fn polyline_capsules(polyline: &[Point], radius_m: f64) -> Vec<Vec<[f32; 2]>> {
    match polyline {
        [] => Vec::new(),
        [p] => vec![capsule_outline(*p, *p, radius_m)],
        _ => polyline
            .windows(2)
            .map(|w| capsule_outline(w[0], w[1], radius_m))
            .collect(),
    }
}

/// A window of grid cells: columns `col..col + width`, rows `row..row + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellWindow {
    /// First column.
    pub col: usize,
    /// First row (row 0 is the bottom).
    pub row: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// The free cells' bounding box grown by `margin` cells (clamped to the grid), or the whole
/// grid when no cell is free. Scanned maps are mostly unknown (occupied) space around the
/// building: drawing only this window keeps the picture, and the view's framing, on the
/// part the robots can use.
pub fn free_window(grid: &OccupancyGrid, margin: usize) -> CellWindow {
    let (mut c0, mut r0, mut c1, mut r1) = (usize::MAX, usize::MAX, 0, 0);
    for (k, &occ) in grid.occupied.iter().enumerate() {
        if !occ {
            let (c, r) = (k % grid.width.max(1), k / grid.width.max(1));
            c0 = c0.min(c);
            c1 = c1.max(c);
            r0 = r0.min(r);
            r1 = r1.max(r);
        }
    }
    if c0 == usize::MAX {
        return CellWindow {
            col: 0,
            row: 0,
            width: grid.width,
            height: grid.height,
        };
    }
    let col = c0.saturating_sub(margin);
    let row = r0.saturating_sub(margin);
    let end_col = (c1 + margin + 1).min(grid.width);
    let end_row = (r1 + margin + 1).min(grid.height);
    CellWindow {
        col,
        row,
        width: end_col - col,
        height: end_row - row,
    }
}

/// The cells of `window` as RGBA8 pixels, `window.width × window.height`, occupied cells
/// grey and free cells transparent. Image row 0 is the window's bottom row (the lowest
/// y): the map view flips y (see `Recorder`), so the picture comes out upright.
pub fn grid_rgba(grid: &OccupancyGrid, window: CellWindow) -> Vec<u8> {
    const OCCUPIED: [u8; 4] = [110, 110, 116, 255];
    const FREE: [u8; 4] = [0, 0, 0, 0];
    let mut px = Vec::with_capacity(4 * window.width * window.height);
    for r in window.row..window.row + window.height {
        let start = r * grid.width + window.col;
        let row = grid
            .occupied
            .get(start..start + window.width)
            .unwrap_or(&[]);
        px.extend(
            row.iter()
                .flat_map(|&occ| if occ { OCCUPIED } else { FREE }),
        );
    }
    px
}

/// The boundary between occupied and free cells inside `window`, as segments along the
/// cell edges in world metres, each maximal straight run one segment. Drawn as lines of a
/// fixed width on screen, it keeps a wall one cell thick visible at any zoom, where the
/// image's pixels alone shrink below a screen pixel and drop out. The window's own border
/// is not a boundary.
pub fn grid_edges(grid: &OccupancyGrid, window: CellWindow) -> Vec<[Point; 2]> {
    let occ = |c: usize, r: usize| grid.is_occupied(c, r);
    let res = grid.resolution_m;
    let at = |c: usize, r: usize| {
        Point::new(
            grid.origin.x + c as f64 * res,
            grid.origin.y + r as f64 * res,
        )
    };
    let (c0, r0) = (window.col, window.row);
    let (c1, r1) = (window.col + window.width, window.row + window.height);
    let mut edges = Vec::new();
    // Horizontal edges: the line y = r between cell rows r − 1 and r.
    for r in r0 + 1..r1 {
        let mut run: Option<usize> = None;
        for c in c0..=c1 {
            let edge = c < c1 && occ(c, r - 1) != occ(c, r);
            match (edge, run) {
                (true, None) => run = Some(c),
                (false, Some(start)) => {
                    edges.push([at(start, r), at(c, r)]);
                    run = None;
                }
                _ => {}
            }
        }
    }
    // Vertical edges: the line x = c between cell columns c − 1 and c.
    for c in c0 + 1..c1 {
        let mut run: Option<usize> = None;
        for r in r0..=r1 {
            let edge = r < r1 && occ(c - 1, r) != occ(c, r);
            match (edge, run) {
                (true, None) => run = Some(r),
                (false, Some(start)) => {
                    edges.push([at(c, start), at(c, r)]);
                    run = None;
                }
                _ => {}
            }
        }
    }
    edges
}

/// A point as rerun's `[x, y]`.
#[inline]
pub fn xy(p: Point) -> [f32; 2] {
    [p.x as f32, p.y as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_outline_keeps_its_distance_from_the_segment() {
        let a = Point::new(1.0, 2.0);
        let b = Point::new(4.0, 6.0);
        let strip = capsule_outline(a, b, 0.5);
        assert_eq!(strip.first(), strip.last(), "closed");
        for p in &strip {
            let p = Point::new(f64::from(p[0]), f64::from(p[1]));
            // Distance to the segment a–b.
            let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
            let dist = (p - (a + t * (b - a))).norm();
            assert!((dist - 0.5).abs() < 1e-5, "{dist}");
        }
    }

    #[test]
    fn point_region_is_a_circle() {
        let c = Point::new(-3.0, 0.5);
        let regions = polyline_capsules(&[c], 2.0);
        assert_eq!(regions.len(), 1);
        for p in &regions[0] {
            let r = (Point::new(f64::from(p[0]), f64::from(p[1])) - c).norm();
            assert!((r - 2.0).abs() < 1e-5);
        }
    }

    #[test]
    fn grid_pixels_follow_cells() {
        let grid = OccupancyGrid {
            width: 2,
            height: 1,
            resolution_m: 0.5,
            origin: Point::new(0.0, 0.0),
            occupied: vec![true, false],
        };
        let whole = CellWindow {
            col: 0,
            row: 0,
            width: 2,
            height: 1,
        };
        let px = grid_rgba(&grid, whole);
        assert_eq!(px.len(), 8);
        assert_eq!(px[3], 255);
        assert_eq!(px[7], 0);
    }

    #[test]
    fn grid_edges_outline_a_one_cell_wall_and_a_block() {
        // 8 × 6 cells of 0.5 m from (10, 20): a wall along row 1, columns 1..=4, and a
        // 2 × 2 block at columns 5..=6, rows 3..=4.
        let mut grid = OccupancyGrid::new(8, 6, 0.5, Point::new(10.0, 20.0));
        for c in 1..=4 {
            grid.set(c, 1, true);
        }
        for (c, r) in [(5, 3), (6, 3), (5, 4), (6, 4)] {
            grid.set(c, r, true);
        }
        let whole = CellWindow {
            col: 0,
            row: 0,
            width: 8,
            height: 6,
        };
        let p = |c: f64, r: f64| Point::new(10.0 + 0.5 * c, 20.0 + 0.5 * r);
        let mut edges = grid_edges(&grid, whole);
        let key = |e: &[Point; 2]| (e[0].x, e[0].y, e[1].x, e[1].y);
        edges.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
        let mut expected = vec![
            // The wall: two long sides, two ends.
            [p(1.0, 1.0), p(5.0, 1.0)],
            [p(1.0, 2.0), p(5.0, 2.0)],
            [p(1.0, 1.0), p(1.0, 2.0)],
            [p(5.0, 1.0), p(5.0, 2.0)],
            // The block's four sides.
            [p(5.0, 3.0), p(7.0, 3.0)],
            [p(5.0, 5.0), p(7.0, 5.0)],
            [p(5.0, 3.0), p(5.0, 5.0)],
            [p(7.0, 3.0), p(7.0, 5.0)],
        ];
        expected.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
        assert_eq!(edges, expected);
        // A window that cuts the wall: its border is not an edge.
        let part = CellWindow {
            col: 2,
            row: 0,
            width: 2,
            height: 3,
        };
        let mut edges = grid_edges(&grid, part);
        edges.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
        assert_eq!(
            edges,
            vec![[p(2.0, 1.0), p(4.0, 1.0)], [p(2.0, 2.0), p(4.0, 2.0)]]
        );
    }

    #[test]
    fn free_window_frames_the_free_cells_with_a_margin() {
        // 10 × 8, free cells at columns 3..=5, rows 2..=3.
        let (width, height) = (10, 8);
        let occupied = (0..width * height)
            .map(|k| !((3..=5).contains(&(k % width)) && (2..=3).contains(&(k / width))))
            .collect();
        let grid = OccupancyGrid {
            width,
            height,
            resolution_m: 1.0,
            origin: Point::origin(),
            occupied,
        };
        assert_eq!(
            free_window(&grid, 1),
            CellWindow {
                col: 2,
                row: 1,
                width: 5,
                height: 4
            }
        );
        assert_eq!(
            free_window(&grid, 5),
            CellWindow {
                col: 0,
                row: 0,
                width: 10,
                height: 8
            }
        );
        let px = grid_rgba(&grid, free_window(&grid, 0));
        assert_eq!(px.len(), 4 * 3 * 2);
        assert!(px.chunks(4).all(|p| p[3] == 0), "all free");
        let full = OccupancyGrid {
            occupied: vec![true; 4],
            width: 2,
            height: 2,
            ..grid
        };
        assert_eq!(
            free_window(&full, 3),
            CellWindow {
                col: 0,
                row: 0,
                width: 2,
                height: 2
            }
        );
    }
}
