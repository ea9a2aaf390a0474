//! The static part of a mission as the recorder draws it, and the part of the map the view
//! is framed on.

use super::shapes::{CellWindow, free_window};
use crate::Point;
use crate::world::{OccupancyGrid, World};

/// A box `[[xmin, ymin], [xmax, ymax]]` in world metres.
pub type Bounds = [[f64; 2]; 2];

/// Space kept around the team's positions and paths on an occupancy grid, metres: enough
/// to show the walls of the corridors they move in.
pub const FRAME_MARGIN_M: f64 = 2.0;

/// Space kept around the box of a grid's free cells, metres: the frame may reach this far
/// beyond them, so that the building's outer walls stay in view.
pub const WALL_MARGIN_M: f64 = 0.5;

/// The map as the recorder draws it.
#[derive(Clone, Copy, Debug)]
pub enum MapGeometry<'a> {
    /// Vector walls, drawn as line strips.
    Walls(&'a [[Point; 2]]),
    /// An occupancy grid, drawn as an image placed by its origin and resolution, with the
    /// boundary of its occupied cells as line strips.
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

    /// The area the map view is framed on at the start of a mission, before any path is
    /// known: the base, the robots and the waypoints, and
    /// - on a vector map, every wall (the drawing is the building);
    /// - on an occupancy grid, [`FRAME_MARGIN_M`] around them, within the box of the
    ///   grid's free cells grown by [`WALL_MARGIN_M`]. A scanned map is mostly space outside the building, free or
    ///   unknown, so the view is framed on the part the mission uses, not on the grid.
    ///
    /// The recorder grows it by [`Scene::framing`] to hold each path as it is planned.
    pub fn extent(&self) -> Option<Bounds> {
        let walls = match self.map {
            MapGeometry::Walls(walls) => bbox(walls.iter().flatten().copied()),
            MapGeometry::Grid(_) => None,
        };
        let team = std::iter::once(self.base)
            .chain(self.robots.iter().copied())
            .chain(self.waypoints.iter().copied());
        self.framing().add(walls, team)
    }

    /// How the frame grows to hold more points: by the rule of [`Scene::extent`].
    pub fn framing(&self) -> Framing {
        match self.map {
            MapGeometry::Walls(_) => Framing {
                margin_m: 0.0,
                within: None,
            },
            MapGeometry::Grid(grid) => {
                // The walls that bound the free cells stay in view.
                let margin_cells = (WALL_MARGIN_M / grid.resolution_m).ceil() as usize;
                Framing {
                    margin_m: FRAME_MARGIN_M,
                    within: cells_box(grid, free_window(grid, margin_cells)),
                }
            }
        }
    }
}

/// How a view's frame grows to hold more points: each gets `margin_m` around it, within
/// `within` (when given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    /// Space kept around the points, metres.
    pub margin_m: f64,
    /// The frame grows no further than this (the box of a grid's free cells).
    pub within: Option<Bounds>,
}

impl Framing {
    /// `frame` grown to hold `points`.
    pub fn add(
        &self,
        frame: Option<Bounds>,
        points: impl IntoIterator<Item = Point>,
    ) -> Option<Bounds> {
        let around = bbox(points).map(|b| grow(b, self.margin_m));
        let clipped = match (around, self.within) {
            (Some(a), Some(within)) => intersect(a, within).or(Some(a)),
            (a, _) => a,
        };
        union(frame, clipped)
    }
}

/// The box around `points` (non-finite ones left out), or `None` for none.
pub fn bbox(points: impl IntoIterator<Item = Point>) -> Option<Bounds> {
    points
        .into_iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .fold(None, |acc: Option<Bounds>, p| {
            let [min, max] = acc.unwrap_or([[p.x, p.y], [p.x, p.y]]);
            Some([
                [min[0].min(p.x), min[1].min(p.y)],
                [max[0].max(p.x), max[1].max(p.y)],
            ])
        })
}

/// `b` grown by `m` on every side.
pub fn grow(b: Bounds, m: f64) -> Bounds {
    [[b[0][0] - m, b[0][1] - m], [b[1][0] + m, b[1][1] + m]]
}

/// The box around both.
pub fn union(a: Option<Bounds>, b: Option<Bounds>) -> Option<Bounds> {
    match (a, b) {
        (Some(a), Some(b)) => Some([
            [a[0][0].min(b[0][0]), a[0][1].min(b[0][1])],
            [a[1][0].max(b[1][0]), a[1][1].max(b[1][1])],
        ]),
        (a, b) => a.or(b),
    }
}

/// The common part, `None` when they do not overlap.
pub fn intersect(a: Bounds, b: Bounds) -> Option<Bounds> {
    let min = [a[0][0].max(b[0][0]), a[0][1].max(b[0][1])];
    let max = [a[1][0].min(b[1][0]), a[1][1].min(b[1][1])];
    (min[0] <= max[0] && min[1] <= max[1]).then_some([min, max])
}

/// Whether `outer` holds `inner`.
pub fn contains(outer: Bounds, inner: Bounds) -> bool {
    outer[0][0] <= inner[0][0]
        && outer[0][1] <= inner[0][1]
        && outer[1][0] >= inner[1][0]
        && outer[1][1] >= inner[1][1]
}

/// The world box of a window of cells.
pub fn cells_box(grid: &OccupancyGrid, w: CellWindow) -> Option<Bounds> {
    if w.width == 0 || w.height == 0 {
        return None;
    }
    let res = grid.resolution_m;
    Some([
        [
            grid.origin.x + w.col as f64 * res,
            grid.origin.y + w.row as f64 * res,
        ],
        [
            grid.origin.x + (w.col + w.width) as f64 * res,
            grid.origin.y + (w.row + w.height) as f64 * res,
        ],
    ])
}

/// The cells of `grid` that cover `b` (clamped to the grid), or `None` when `b` misses
/// the grid.
pub fn cells_covering(grid: &OccupancyGrid, b: Bounds) -> Option<CellWindow> {
    let res = grid.resolution_m;
    let cell = |v: f64, o: f64, n: usize| ((v - o) / res).clamp(0.0, n as f64);
    let c0 = cell(b[0][0], grid.origin.x, grid.width).floor() as usize;
    let r0 = cell(b[0][1], grid.origin.y, grid.height).floor() as usize;
    let c1 = cell(b[1][0], grid.origin.x, grid.width).ceil() as usize;
    let r1 = cell(b[1][1], grid.origin.y, grid.height).ceil() as usize;
    (c1 > c0 && r1 > r0).then_some(CellWindow {
        col: c0,
        row: r0,
        width: c1 - c0,
        height: r1 - r0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 × 100 m grid of 0.5 m cells, all free but a square room's walls at 40..60 m
    /// (one cell thick): like a scanned map whose background is free.
    fn room_in_a_free_field() -> OccupancyGrid {
        let mut grid = OccupancyGrid::new(200, 200, 0.5, Point::new(-50.0, -50.0));
        for k in 80..=120 {
            for (c, r) in [(k, 80), (k, 120), (80, k), (120, k)] {
                grid.set(c, r, true);
            }
        }
        grid
    }

    fn scene<'a>(map: MapGeometry<'a>, robots: &'a [Point], waypoints: &'a [Point]) -> Scene<'a> {
        Scene {
            name: "t",
            map,
            base: Point::new(-5.0, -5.0),
            robots,
            leader: robots.len(),
            radius_m: 0.2,
            max_speed_mps: 1.0,
            waypoints,
            goal_tolerance_m: 0.5,
            confidence: 0.75,
            a_min: vec![0.0; robots.len() + 1],
        }
    }

    #[test]
    fn a_grid_is_framed_on_the_team_with_a_margin_not_on_the_free_field() {
        let grid = room_in_a_free_field();
        let robots = [Point::new(-4.0, -5.0)];
        let waypoints = [Point::new(5.0, 6.0)];
        let s = scene(MapGeometry::Grid(&grid), &robots, &waypoints);
        let m = FRAME_MARGIN_M;
        assert_eq!(s.extent(), Some([[-5.0 - m, -5.0 - m], [5.0 + m, 6.0 + m]]));
        // A planned path that leaves the frame grows it, by the same margin.
        let grown = s.framing().add(s.extent(), [Point::new(8.0, 0.0)]).unwrap();
        assert_eq!(grown, [[-5.0 - m, -5.0 - m], [8.0 + m, 6.0 + m]]);
        // One inside it does not.
        assert_eq!(
            s.framing().add(Some(grown), [Point::new(0.0, 0.0)]),
            Some(grown)
        );
    }

    #[test]
    fn a_grid_frame_stays_within_the_free_cells() {
        // Free only inside the room (the field is unknown, so occupied).
        let mut grid = room_in_a_free_field();
        for r in 0..200 {
            for c in 0..200 {
                if !(81..120).contains(&c) || !(81..120).contains(&r) {
                    grid.set(c, r, true);
                }
            }
        }
        let robots = [Point::new(-9.0, -9.0)];
        let waypoints = [Point::new(9.0, 9.0)];
        let s = scene(MapGeometry::Grid(&grid), &robots, &waypoints);
        // The free cells span 81..=119, i.e. -9.5 to 10 m, and the walls around them
        // stay in view.
        let w = WALL_MARGIN_M;
        assert_eq!(
            s.extent(),
            Some([[-9.5 - w, -9.5 - w], [10.0 + w, 10.0 + w]])
        );
    }

    #[test]
    fn a_vector_map_is_framed_on_its_walls() {
        let p = Point::new;
        let walls = [
            [p(-20.0, -10.0), p(20.0, -10.0)],
            [p(20.0, -10.0), p(20.0, 10.0)],
        ];
        let robots = [p(0.0, 0.0)];
        let s = scene(MapGeometry::Walls(&walls), &robots, &[]);
        assert_eq!(s.extent(), Some([[-20.0, -10.0], [20.0, 10.0]]));
    }

    #[test]
    fn cells_covering_a_box_round_outwards_and_clamp() {
        let grid = room_in_a_free_field();
        let w = cells_covering(&grid, [[-0.2, 0.3], [1.1, 1.0]]).unwrap();
        assert_eq!(
            w,
            CellWindow {
                col: 99,
                row: 100,
                width: 4,
                height: 2
            }
        );
        assert_eq!(cells_box(&grid, w), Some([[-0.5, 0.0], [1.5, 1.0]]));
        let all = cells_covering(&grid, [[-1e3, -1e3], [1e3, 1e3]]).unwrap();
        assert_eq!((all.col, all.row, all.width, all.height), (0, 0, 200, 200));
        assert_eq!(cells_covering(&grid, [[60.0, 0.0], [70.0, 1.0]]), None);
    }
}
