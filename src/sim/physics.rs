//! The Rapier world and the collision monitor.
//!
//! Walls are fixed colliders without a parent body: segments for vector maps, rectangles
//! merged from runs of occupied cells for occupancy grids, and the four edges of the
//! workspace bounds. Robots are kinematic position-based bodies with ball colliders that
//! activate kinematic–fixed and kinematic–kinematic contacts (off by default in rapier).
//! The base is a fixed sensor and never counts as a collision.
//!
//! Kinematic robots among fixed walls need no integration, so each step places the bodies
//! at the plan's pose and runs Rapier's collision pipeline (broad and narrow phase) on it.
//! The contact graph then describes the current pose exactly; a full `PhysicsWorld::step`
//! with `set_next_kinematic_translation` reports the same contacts one step late, at
//! several times the cost per step (`cargo bench --bench sim`).
//! Contact recycling is off, so manifold distances are fresh every step.

use rapier2d::prelude::*;

use crate::Point;
use crate::world::{Map, OccupancyGrid};

/// A disk is in contact when it penetrates a wall or another disk deeper than this,
/// metres. It absorbs rapier's single-precision round-off for robots that graze a wall
/// at zero clearance.
pub const CONTACT_TOLERANCE_M: f64 = 1e-4;

/// `user_data` of wall colliders; robots carry `1 + index`, the base [`BASE_TAG`].
const WALL_TAG: u128 = 0;
const BASE_TAG: u128 = u128::MAX;

/// The start of one contact episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ContactStart {
    /// Robot index (0-based: node `robot + 1`).
    pub robot: usize,
    /// What it touched (robot indices 0-based here).
    pub other: Other,
    /// Robot centre when it happened.
    pub position: Point,
    /// Physics step of the pose.
    pub step: u64,
}

/// What a robot touched, with 0-based robot indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Other {
    Wall,
    Robot(usize),
}

pub(crate) struct Physics {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    colliders: Vec<ColliderHandle>,
    /// The current pose.
    pose: Vec<Point>,
    /// Step index of `pose`.
    pose_step: u64,
    /// Contact state per robot with any wall.
    wall_contact: Vec<bool>,
    /// Contact state per robot pair (i < j), row-major N×N.
    robot_contact: Vec<bool>,
    /// Scratch for the current scan.
    wall_now: Vec<bool>,
    robot_now: Vec<bool>,
}

fn vec2(p: Point) -> Vector {
    Vector::new(p.x as Real, p.y as Real)
}

impl Physics {
    /// Builds the world with the team at `robots`, at step `step`.
    pub fn new(
        map: &Map,
        base: Point,
        robots: &[Point],
        radius_m: f64,
        dt_secs: f64,
        step: u64,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        // Only the collision pipeline runs; dt is recorded for consistency.
        world.integration_parameters.dt = dt_secs as Real;
        // Exact contact distances every step: no recycling of stale manifolds.
        world
            .integration_parameters
            .normalized_contact_recycle_distance = 0.0;

        let add_wall = |world: &mut PhysicsWorld, builder: ColliderBuilder| {
            world.insert_collider(builder.user_data(WALL_TAG), None);
        };
        if let Some(walls) = map.walls() {
            for [a, b] in walls {
                if (a - b).norm() > 0.0 {
                    add_wall(&mut world, ColliderBuilder::segment(vec2(*a), vec2(*b)));
                }
            }
        }
        if let Some(grid) = map.grid() {
            for [c0, c1, r0, r1] in merge_cells(grid) {
                let res = grid.resolution_m;
                let hx = 0.5 * (c1 - c0) as f64 * res;
                let hy = 0.5 * (r1 - r0) as f64 * res;
                let cx = grid.origin.x + c0 as f64 * res + hx;
                let cy = grid.origin.y + r0 as f64 * res + hy;
                add_wall(
                    &mut world,
                    ColliderBuilder::cuboid(hx as Real, hy as Real)
                        .translation(Vector::new(cx as Real, cy as Real)),
                );
            }
        }
        // Leaving the workspace counts as touching a wall, as in `Map::disk_is_free`.
        let b = map.bounds();
        let corners = [
            Point::new(b.min.x, b.min.y),
            Point::new(b.max.x, b.min.y),
            Point::new(b.max.x, b.max.y),
            Point::new(b.min.x, b.max.y),
        ];
        for k in 0..4 {
            add_wall(
                &mut world,
                ColliderBuilder::segment(vec2(corners[k]), vec2(corners[(k + 1) % 4])),
            );
        }

        world.insert_collider(
            ColliderBuilder::ball(radius_m as Real)
                .translation(vec2(base))
                .sensor(true)
                .user_data(BASE_TAG),
            None,
        );

        let active = ActiveCollisionTypes::default()
            | ActiveCollisionTypes::KINEMATIC_FIXED
            | ActiveCollisionTypes::KINEMATIC_KINEMATIC;
        let mut bodies = Vec::with_capacity(robots.len());
        let mut colliders = Vec::with_capacity(robots.len());
        for (i, p) in robots.iter().enumerate() {
            let (body, collider) = world.insert(
                RigidBodyBuilder::kinematic_position_based().translation(vec2(*p)),
                ColliderBuilder::ball(radius_m as Real)
                    .active_collision_types(active)
                    .user_data(1 + i as u128),
            );
            bodies.push(body);
            colliders.push(collider);
        }
        let n = robots.len();
        Self {
            world,
            bodies,
            colliders,
            pose: robots.to_vec(),
            pose_step: step,
            wall_contact: vec![false; n],
            robot_contact: vec![false; n * n],
            wall_now: vec![false; n],
            robot_now: vec![false; n * n],
        }
    }

    /// Moves the team to `next`, the pose of step `step`, and appends the contact episodes
    /// that start there to `out`.
    pub fn step(&mut self, next: &[Point], step: u64, out: &mut Vec<ContactStart>) {
        for (handle, p) in self.bodies.iter().zip(next) {
            if let Some(body) = self.world.bodies.get_mut(*handle) {
                body.set_translation(vec2(*p), true);
            }
        }
        self.pose.copy_from_slice(next);
        self.pose_step = step;
        self.detect(out);
    }

    /// Runs collision detection at the current pose and records rising edges.
    pub fn detect(&mut self, out: &mut Vec<ContactStart>) {
        self.world.detect_collisions(&(), &());
        self.scan(out);
    }

    /// Reads the contact graph (which describes `self.pose`) and records rising edges.
    fn scan(&mut self, out: &mut Vec<ContactStart>) {
        let n = self.colliders.len();
        self.wall_now.fill(false);
        self.robot_now.fill(false);
        let tol = -CONTACT_TOLERANCE_M as Real;
        for (i, &handle) in self.colliders.iter().enumerate() {
            for pair in self.world.narrow_phase.contact_pairs_with(handle) {
                let depth = pair
                    .manifolds()
                    .iter()
                    .flat_map(|m| m.points.iter())
                    .map(|p| p.dist)
                    .fold(Real::INFINITY, Real::min);
                if depth >= tol {
                    continue;
                }
                let other = if pair.collider1 == handle {
                    pair.collider2
                } else {
                    pair.collider1
                };
                match self.world.colliders.get(other).map(|c| c.user_data) {
                    Some(WALL_TAG) => self.wall_now[i] = true,
                    Some(BASE_TAG) | None => {}
                    Some(tag) => {
                        let j = (tag - 1) as usize;
                        if j > i && j < n {
                            self.robot_now[i * n + j] = true;
                        }
                    }
                }
            }
        }
        for i in 0..n {
            if self.wall_now[i] && !self.wall_contact[i] {
                out.push(ContactStart {
                    robot: i,
                    other: Other::Wall,
                    position: self.pose[i],
                    step: self.pose_step,
                });
            }
            for j in i + 1..n {
                let k = i * n + j;
                if self.robot_now[k] && !self.robot_contact[k] {
                    out.push(ContactStart {
                        robot: i,
                        other: Other::Robot(j),
                        position: self.pose[i],
                        step: self.pose_step,
                    });
                }
            }
        }
        self.wall_contact.copy_from_slice(&self.wall_now);
        self.robot_contact.copy_from_slice(&self.robot_now);
    }
}

/// Merges the occupied cells of `grid` into rectangles `[c0, c1, r0, r1]` (half-open cell
/// ranges): maximal horizontal runs per row, stacked while the run below has the same
/// columns. Deterministic, in row-major order of the rectangles' top rows.
pub(crate) fn merge_cells(grid: &OccupancyGrid) -> Vec<[usize; 4]> {
    let (w, h) = (grid.width, grid.height);
    let mut done = Vec::new();
    // Open rectangles, sorted by c0: [c0, c1, r0].
    let mut open: Vec<[usize; 3]> = Vec::new();
    let mut next_open: Vec<[usize; 3]> = Vec::new();
    for r in 0..=h {
        next_open.clear();
        let mut k = 0; // cursor into `open`
        let mut c = 0;
        while r < h && c < w {
            if !grid.occupied[r * w + c] {
                c += 1;
                continue;
            }
            let c0 = c;
            while c < w && grid.occupied[r * w + c] {
                c += 1;
            }
            let c1 = c;
            // Close open rectangles that end before this run.
            while k < open.len() && open[k][0] < c0 {
                done.push([open[k][0], open[k][1], open[k][2], r]);
                k += 1;
            }
            if k < open.len() && open[k][0] == c0 && open[k][1] == c1 {
                next_open.push(open[k]);
                k += 1;
            } else {
                next_open.push([c0, c1, r]);
            }
        }
        for o in &open[k..] {
            done.push([o[0], o[1], o[2], r]);
        }
        std::mem::swap(&mut open, &mut next_open);
    }
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: &[&str]) -> OccupancyGrid {
        // rows[0] is the top row; row 0 of the grid is the bottom.
        let height = rows.len();
        let width = rows[0].len();
        let mut occupied = vec![false; width * height];
        for (k, row) in rows.iter().enumerate() {
            let r = height - 1 - k;
            for (c, ch) in row.chars().enumerate() {
                occupied[r * width + c] = ch == '#';
            }
        }
        OccupancyGrid {
            width,
            height,
            resolution_m: 1.0,
            origin: Point::new(0.0, 0.0),
            occupied,
        }
    }

    fn covered(rects: &[[usize; 4]], w: usize, h: usize) -> Vec<u32> {
        let mut count = vec![0; w * h];
        for &[c0, c1, r0, r1] in rects {
            for r in r0..r1 {
                for c in c0..c1 {
                    count[r * w + c] += 1;
                }
            }
        }
        count
    }

    #[test]
    fn merged_rectangles_cover_each_occupied_cell_once() {
        let g = grid(&["##..###", "##..#.#", "......#", "####..#", "#..#..."]);
        let rects = merge_cells(&g);
        let count = covered(&rects, g.width, g.height);
        for (k, &occ) in g.occupied.iter().enumerate() {
            assert_eq!(count[k], u32::from(occ), "cell {k}");
        }
        // The 2×2 block at the top left is one rectangle.
        assert!(rects.contains(&[0, 2, 3, 5]));
        // The right column below the top row is one rectangle of height 3.
        assert!(rects.contains(&[6, 7, 1, 4]));
    }

    #[test]
    fn full_grid_is_one_rectangle() {
        let g = grid(&["###", "###"]);
        assert_eq!(merge_cells(&g), vec![[0, 3, 0, 2]]);
    }
}
