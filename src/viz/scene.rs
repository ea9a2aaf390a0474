//! The static part of a mission as the recorder draws it.

use super::shapes::free_window;
use crate::Point;
use crate::world::{OccupancyGrid, World};

/// Occupied cells kept around the free space of a grid map.
pub(crate) const GRID_MARGIN_CELLS: usize = 10;

/// The map as the recorder draws it.
#[derive(Clone, Copy, Debug)]
pub enum MapGeometry<'a> {
    /// Vector walls, drawn as line strips.
    Walls(&'a [[Point; 2]]),
    /// An occupancy grid, drawn as an image placed by its origin and resolution.
    Grid(&'a OccupancyGrid),
}

/// The static part of a mission: what [`Observer::world`](crate::sim::Observer::world)
/// records, in a form that tests and tools can build without a world file.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    /// Mission name (the recording's name).
    pub name: &'a str,
    /// The map.
    pub map: MapGeometry<'a>,
    /// x_0, the operating center.
    pub base: Point,
    /// Initial robot positions x_1..x_N.
    pub robots: &'a [Point],
    /// Node index of the leader ℓ (1..=N).
    pub leader: usize,
    /// Robot disk radius, metres.
    pub radius_m: f64,
    /// Maximum robot speed, metres per second (paces the plan playback of `relaynet plan`).
    pub max_speed_mps: f64,
    /// The leader's waypoints.
    pub waypoints: &'a [Point],
    /// δ, the goal tolerance, metres (drawn around each waypoint).
    pub goal_tolerance_m: f64,
    /// ε of eq. (2).
    pub confidence: f64,
    /// a_i,min for nodes 0..=N.
    pub a_min: Vec<f64>,
}

impl<'a> Scene<'a> {
    /// The box `[min, max]` around the map, the base, the robots and the waypoints (for a
    /// grid, its free part), metres.
    pub fn extent(&self) -> Option<[[f64; 2]; 2]> {
        let mut points: Vec<Point> = Vec::new();
        match self.map {
            MapGeometry::Walls(walls) => points.extend(walls.iter().flatten().copied()),
            MapGeometry::Grid(grid) => {
                let w = free_window(grid, GRID_MARGIN_CELLS);
                let res = grid.resolution_m;
                let corner = |c: usize, r: usize| {
                    Point::new(
                        grid.origin.x + c as f64 * res,
                        grid.origin.y + r as f64 * res,
                    )
                };
                points.push(corner(w.col, w.row));
                points.push(corner(w.col + w.width, w.row + w.height));
            }
        }
        points.push(self.base);
        points.extend(self.robots.iter().chain(self.waypoints).copied());
        let finite = points.iter().filter(|p| p.x.is_finite() && p.y.is_finite());
        finite.fold(None, |acc: Option<[[f64; 2]; 2]>, p| {
            let [min, max] = acc.unwrap_or([[p.x, p.y], [p.x, p.y]]);
            Some([
                [min[0].min(p.x), min[1].min(p.y)],
                [max[0].max(p.x), max[1].max(p.y)],
            ])
        })
    }

    /// The scene of a validated world.
    pub fn of_world(world: &'a World) -> Self {
        let map = match (world.map.walls(), world.map.grid()) {
            (Some(walls), _) => MapGeometry::Walls(walls),
            (None, Some(grid)) => MapGeometry::Grid(grid),
            (None, None) => MapGeometry::Walls(&[]),
        };
        Self {
            name: &world.name,
            map,
            base: world.team.base,
            robots: &world.team.robots,
            leader: world.team.leader,
            radius_m: world.team.radius_m,
            max_speed_mps: world.team.max_speed_mps,
            waypoints: &world.mission.waypoints,
            goal_tolerance_m: world.mission.goal_tolerance_m,
            confidence: world.requirements.confidence,
            a_min: world.a_min(),
        }
    }
}
