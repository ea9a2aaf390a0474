//! Maps: vector walls (parry2d) or ROS occupancy grids, and their geometry queries.
//!
//! SKELETON: the world helper owns this file and fills it in.

use crate::Point;

/// Axis-aligned bounds of the workspace, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower-left corner.
    pub min: Point,
    /// Upper-right corner.
    pub max: Point,
}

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

/// The obstacle map.
#[derive(Clone, Debug)]
pub struct Map {
    _todo: (),
}

impl Map {
    /// Workspace bounds.
    pub fn bounds(&self) -> Bounds {
        todo!("world helper")
    }
    /// Number of obstacles the straight link a–b crosses (0 = line of sight).
    pub fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        let _ = (a, b);
        todo!("world helper")
    }
    /// True when the closed disk lies inside the bounds and touches no obstacle.
    pub fn disk_is_free(&self, center: Point, radius_m: f64) -> bool {
        let _ = (center, radius_m);
        todo!("world helper")
    }
    /// True when the disk swept from `a` to `b` (a capsule) is free.
    pub fn capsule_is_free(&self, a: Point, b: Point, radius_m: f64) -> bool {
        let _ = (a, b, radius_m);
        todo!("world helper")
    }
    /// Wall segments, for vector maps.
    pub fn walls(&self) -> Option<&[[Point; 2]]> {
        todo!("world helper")
    }
    /// The grid, for occupancy maps.
    pub fn grid(&self) -> Option<&OccupancyGrid> {
        todo!("world helper")
    }
    /// A grid of the map at `resolution_m` with obstacles inflated by `inflate_m` (for A*).
    pub fn rasterize(&self, resolution_m: f64, inflate_m: f64) -> OccupancyGrid {
        let _ = (resolution_m, inflate_m);
        todo!("world helper")
    }
}
