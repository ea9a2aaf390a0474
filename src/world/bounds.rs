//! Axis-aligned bounds of the workspace.

use crate::Point;

/// Axis-aligned bounds of the workspace, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower-left corner.
    pub min: Point,
    /// Upper-right corner.
    pub max: Point,
}

impl Bounds {
    /// The bounds with corners `min` and `max`.
    pub fn new(min: Point, max: Point) -> Bounds {
        Bounds { min, max }
    }
    /// Width (x extent), metres.
    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }
    /// Height (y extent), metres.
    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }
    /// True when the closed disk lies inside the closed bounds.
    pub fn contains_disk(&self, center: Point, radius_m: f64) -> bool {
        center.x - radius_m >= self.min.x
            && center.x + radius_m <= self.max.x
            && center.y - radius_m >= self.min.y
            && center.y + radius_m <= self.max.y
    }
}
