//! RANDOMSTATE: the state samplers of Sec. III-B.
//!
//! - [`UniformSampler`]: every robot uniform over the map bounds (shrunk by the radius),
//!   or, with [`FreeCells`], uniform over the free cells of the map rasterised and inflated
//!   by the radius, i.e. over (Y_free)^N (eq. 8) up to the grid's resolution. In maps of
//!   narrow corridors most of the bounds are walls, and a sample there makes EXTEND stop
//!   at its first step; sampling Y_free instead cost nothing per sample.
//! - [`GoalBiasedSampler`], eq. (7): with probability p_g a state of X_g (the leader
//!   uniform in the δ-ball of its goal, the others uniform), otherwise a uniform state
//!   outside X_g (rejection).
//! - [`PredictedGoalSampler`], Alg. 3: with probability p_g a state of X̃_g = Π_i X̃_i,g
//!   (each robot uniform in its enlarged segment, the leader in its δ-ball), otherwise a
//!   uniform state outside X̃_g (rejection).
//!
//! Membership in X_g or X̃_g is a set of measure comparable to zero in R^{2N} for the
//! uniform branch, so the rejection loop almost never repeats; it is bounded anyway.

use std::sync::Arc;

use rand::RngExt;
use rand::rngs::StdRng;

use super::goal::distance_to_polyline;
use super::{GoalRegion, PredictedGoal};
use crate::Point;
use crate::world::{Bounds, OccupancyGrid};

/// RANDOMSTATE(X): draws one configuration into `out` (length 2N).
pub trait StateSampler {
    /// Draws x̂.
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]);

    /// Told of every state the tree gains (the last state of each EXTEND) and its node
    /// index, for samplers that adapt to the search's progress. Default: ignored.
    fn observe(&mut self, _node: usize, _x: &[f64]) {}

    /// A directed step in place of NEAREST(x̂): the tree node to EXTEND from, with the
    /// target written to `out`. Called before every [`sample`](Self::sample); `None`
    /// (the default) lets the RRT draw x̂ and take its nearest node.
    fn direct(&mut self, _rng: &mut StdRng, _out: &mut [f64]) -> Option<usize> {
        None
    }

    /// A configuration with the leader at its goal that the network should serve, to
    /// root a goal tree at ([`GoalTree`](super::rrt::GoalTree)). Default: none.
    fn goal_config(&mut self, _rng: &mut StdRng) -> Option<Vec<f64>> {
        None
    }
}

/// A uniform point in the disk of radius `r` around `c`.
pub(crate) fn in_disk(rng: &mut StdRng, c: Point, r: f64) -> Point {
    let rho = r * rng.random::<f64>().sqrt();
    let th = std::f64::consts::TAU * rng.random::<f64>();
    Point::new(c.x + rho * th.cos(), c.y + rho * th.sin())
}

/// The free cells of an occupancy grid, for uniform sampling of Y_free.
#[derive(Clone, Debug)]
pub struct FreeCells {
    /// The grid with the cells outside the mask marked occupied.
    grid: OccupancyGrid,
    free: Vec<usize>,
}

impl FreeCells {
    /// The free cells of `grid`; `None` when there is none.
    pub fn new(grid: &OccupancyGrid) -> Option<Self> {
        let free: Vec<bool> = grid.occupied.iter().map(|&o| !o).collect();
        Self::from_mask(grid, &free)
    }

    /// The cells of `grid` where `mask` is true (row-major), e.g. the free cells reachable
    /// from the team ([`super::goal::reachable_cells`]); `None` when there is none.
    pub fn from_mask(grid: &OccupancyGrid, mask: &[bool]) -> Option<Self> {
        assert_eq!(mask.len(), grid.occupied.len(), "mask must match the grid");
        let free: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
        (!free.is_empty()).then(|| Self {
            grid: OccupancyGrid {
                occupied: mask.iter().map(|&m| !m).collect(),
                ..grid.clone()
            },
            free,
        })
    }

    /// A uniform point of the free cells.
    pub fn sample(&self, rng: &mut StdRng) -> Point {
        let i = self.free[rng.random_range(0..self.free.len())];
        let g = &self.grid;
        let (c, r) = (i % g.width, i / g.width);
        Point::new(
            g.origin.x + (c as f64 + rng.random::<f64>()) * g.resolution_m,
            g.origin.y + (r as f64 + rng.random::<f64>()) * g.resolution_m,
        )
    }

    /// True when `p` lies in a free cell.
    pub fn contains(&self, p: Point) -> bool {
        self.grid.is_free_at(p)
    }
}

/// Uniform over the bounds or over free cells, per robot.
#[derive(Clone, Debug)]
pub struct UniformSampler {
    min: Point,
    max: Point,
    free: Option<Arc<FreeCells>>,
}

impl UniformSampler {
    /// Uniform over `bounds` shrunk by `radius_m` (robots whose disk leaves the bounds are
    /// never valid, so drawing them is wasted).
    pub fn new(bounds: Bounds, radius_m: f64) -> Self {
        let shrink = |lo: f64, hi: f64| {
            if hi - lo > 2.0 * radius_m {
                (lo + radius_m, hi - radius_m)
            } else {
                (lo, hi)
            }
        };
        let (x0, x1) = shrink(bounds.min.x, bounds.max.x);
        let (y0, y1) = shrink(bounds.min.y, bounds.max.y);
        Self {
            min: Point::new(x0, y0),
            max: Point::new(x1, y1),
            free: None,
        }
    }

    /// Samples each robot over `cells` instead of the bounds.
    pub fn with_free_cells(mut self, cells: Arc<FreeCells>) -> Self {
        self.free = Some(cells);
        self
    }

    /// True when `p` may be sampled (in a free cell, or anywhere without cells).
    fn admits(&self, p: Point) -> bool {
        self.free.as_ref().is_none_or(|f| f.contains(p))
    }

    fn point(&self, rng: &mut StdRng) -> Point {
        if let Some(free) = &self.free {
            return free.sample(rng);
        }
        Point::new(
            self.min.x + (self.max.x - self.min.x) * rng.random::<f64>(),
            self.min.y + (self.max.y - self.min.y) * rng.random::<f64>(),
        )
    }
}

impl StateSampler for UniformSampler {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        for p in out.chunks_exact_mut(2) {
            let q = self.point(rng);
            p[0] = q.x;
            p[1] = q.y;
        }
    }
}

/// Bounded rejection attempts before accepting a sample as is.
const MAX_REJECTIONS: usize = 64;

/// Eq. (7): goal-biased sampling towards X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }.
#[derive(Clone, Debug)]
pub struct GoalBiasedSampler {
    uniform: UniformSampler,
    leader: usize,
    goal: Point,
    tolerance_m: f64,
    p_goal: f64,
}

impl GoalBiasedSampler {
    /// `leader` is 1-based.
    pub fn new(
        uniform: UniformSampler,
        leader: usize,
        goal: Point,
        tolerance_m: f64,
        p_goal: f64,
    ) -> Self {
        Self {
            uniform,
            leader,
            goal,
            tolerance_m,
            p_goal,
        }
    }
}

impl StateSampler for GoalBiasedSampler {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        let l = self.leader - 1;
        if rng.random::<f64>() < self.p_goal {
            self.uniform.sample(rng, out);
            let q = in_disk(rng, self.goal, self.tolerance_m);
            out[2 * l] = q.x;
            out[2 * l + 1] = q.y;
        } else {
            for _ in 0..MAX_REJECTIONS {
                self.uniform.sample(rng, out);
                let q = Point::new(out[2 * l], out[2 * l + 1]);
                if (q - self.goal).norm() >= self.tolerance_m {
                    break;
                }
            }
        }
    }
}

/// One region X̃_i,g prepared for sampling: the tube of radius r around a polyline.
#[derive(Clone, Debug)]
struct Tube {
    segment: Vec<Point>,
    radius_m: f64,
    lo: Point,
    hi: Point,
}

impl Tube {
    fn new(region: &GoalRegion) -> Self {
        let r = region.radius_m;
        let (mut lo, mut hi) = (region.segment[0], region.segment[0]);
        for p in &region.segment {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        Self {
            segment: region.segment.clone(),
            radius_m: r,
            lo: lo - nalgebra::Vector2::new(r, r),
            hi: hi + nalgebra::Vector2::new(r, r),
        }
    }

    fn contains(&self, p: Point) -> bool {
        distance_to_polyline(&self.segment, p) < self.radius_m
    }

    /// Uniform in the tube (intersected with the free cells of `uniform`, if any) by
    /// rejection from its bounding box.
    fn sample(&self, rng: &mut StdRng, uniform: &UniformSampler) -> Point {
        if self.segment.len() == 1 {
            return in_disk(rng, self.segment[0], self.radius_m);
        }
        for _ in 0..MAX_REJECTIONS {
            let p = Point::new(
                self.lo.x + (self.hi.x - self.lo.x) * rng.random::<f64>(),
                self.lo.y + (self.hi.y - self.lo.y) * rng.random::<f64>(),
            );
            if self.contains(p) && uniform.admits(p) {
                return p;
            }
        }
        // Practically unreachable (a tube fills a good share of its box): a uniform point
        // of γ_k by arc length (never a fixed vertex, so no exact duplicates).
        let len = super::goal::polyline_length(&self.segment);
        super::goal::point_at(&self.segment, len * rng.random::<f64>())
    }
}

/// Alg. 3: sampling biased towards the predicted goal configuration X̃_g.
#[derive(Clone, Debug)]
pub struct PredictedGoalSampler {
    uniform: UniformSampler,
    /// One tube per robot, in node order 1..=N.
    tubes: Vec<Tube>,
    /// Tube indices with the leader first (cheapest rejection test).
    order: Vec<usize>,
    p_goal: f64,
}

impl PredictedGoalSampler {
    /// Samples X̃_g of `goal` with probability `p_goal`.
    pub fn new(uniform: UniformSampler, goal: &PredictedGoal, leader: usize, p_goal: f64) -> Self {
        let mut regions: Vec<&GoalRegion> = goal.regions.iter().collect();
        regions.sort_by_key(|r| r.node);
        let tubes: Vec<Tube> = regions.iter().map(|r| Tube::new(r)).collect();
        let mut order: Vec<usize> = (0..tubes.len()).collect();
        order.sort_by_key(|&i| i + 1 != leader);
        Self {
            uniform,
            tubes,
            order,
            p_goal,
        }
    }

    fn in_region(&self, x: &[f64]) -> bool {
        self.order
            .iter()
            .all(|&i| self.tubes[i].contains(Point::new(x[2 * i], x[2 * i + 1])))
    }
}

impl StateSampler for PredictedGoalSampler {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        if rng.random::<f64>() < self.p_goal {
            for (tube, p) in self.tubes.iter().zip(out.chunks_exact_mut(2)) {
                let q = tube.sample(rng, &self.uniform);
                p[0] = q.x;
                p[1] = q.y;
            }
        } else {
            for _ in 0..MAX_REJECTIONS {
                self.uniform.sample(rng, out);
                if !self.in_region(out) {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn bounds() -> Bounds {
        Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        }
    }

    #[test]
    fn uniform_samples_stay_in_the_shrunk_bounds_with_the_right_mean() {
        let mut s = UniformSampler::new(bounds(), 0.5);
        let mut rng = StdRng::seed_from_u64(1);
        let mut x = [0.0; 6];
        let n = 20_000;
        let mut mean = 0.0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            assert!(x.iter().all(|v| (0.5..=9.5).contains(v)));
            mean += x[0];
        }
        mean /= n as f64;
        // Uniform on [0.5, 9.5]: sd 9/√12 ≈ 2.6, standard error ≈ 0.018; allow 4 s.e.
        assert!(
            (mean - 5.0).abs() < 4.0 * 2.6 / (n as f64).sqrt(),
            "mean {mean}"
        );
    }

    #[test]
    fn free_cell_sampling_avoids_blocked_cells() {
        // A 10 × 10 grid of 1 m cells with its left half blocked.
        let mut occupied = vec![false; 100];
        for r in 0..10 {
            for c in 0..5 {
                occupied[r * 10 + c] = true;
            }
        }
        let grid = OccupancyGrid {
            width: 10,
            height: 10,
            resolution_m: 1.0,
            origin: Point::origin(),
            occupied,
        };
        let cells = Arc::new(FreeCells::new(&grid).unwrap());
        let mut s = UniformSampler::new(bounds(), 0.0).with_free_cells(cells.clone());
        let mut rng = StdRng::seed_from_u64(4);
        let mut x = [0.0; 2];
        let n = 10_000;
        let mut mean = 0.0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            assert!(x[0] >= 5.0 && cells.contains(Point::new(x[0], x[1])));
            mean += x[0];
        }
        mean /= n as f64;
        // Uniform on [5, 10]: sd 5/√12; allow 4 standard errors.
        assert!(
            (mean - 7.5).abs() < 4.0 * 1.44 / (n as f64).sqrt(),
            "mean {mean}"
        );
    }

    #[test]
    fn goal_bias_hits_the_goal_ball_with_probability_p_g() {
        let goal = Point::new(8.0, 8.0);
        let mut s = GoalBiasedSampler::new(UniformSampler::new(bounds(), 0.0), 2, goal, 0.5, 0.3);
        let mut rng = StdRng::seed_from_u64(2);
        let mut x = [0.0; 4];
        let n = 20_000;
        let mut hits = 0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            if (Point::new(x[2], x[3]) - goal).norm() < 0.5 {
                hits += 1;
            }
        }
        let p = hits as f64 / n as f64;
        // Binomial(n, 0.3): s.e. ≈ 0.0032; allow 4 s.e.
        assert!(
            (p - 0.3).abs() < 4.0 * (0.3f64 * 0.7 / n as f64).sqrt(),
            "p = {p}"
        );
    }

    #[test]
    fn predicted_samples_lie_in_their_tubes() {
        let pg = PredictedGoal {
            gamma: vec![Point::new(1.0, 1.0), Point::new(9.0, 1.0)],
            regions: vec![
                GoalRegion {
                    node: 1,
                    segment: vec![Point::new(1.0, 1.0), Point::new(5.0, 1.0)],
                    radius_m: 0.4,
                },
                GoalRegion {
                    node: 2,
                    segment: vec![Point::new(9.0, 1.0)],
                    radius_m: 0.2,
                },
            ],
        };
        let mut s = PredictedGoalSampler::new(UniformSampler::new(bounds(), 0.0), &pg, 2, 1.0);
        let mut rng = StdRng::seed_from_u64(3);
        let mut x = [0.0; 4];
        for _ in 0..2000 {
            s.sample(&mut rng, &mut x);
            assert!(distance_to_polyline(&pg.regions[0].segment, Point::new(x[0], x[1])) < 0.4);
            assert!((Point::new(x[2], x[3]) - Point::new(9.0, 1.0)).norm() < 0.2);
        }
        // With p_g = 0 nothing falls in X̃_g.
        let mut s = PredictedGoalSampler::new(UniformSampler::new(bounds(), 0.0), &pg, 2, 0.0);
        for _ in 0..2000 {
            s.sample(&mut rng, &mut x);
            assert!(!s.in_region(&x));
        }
    }
}
