//! Alg. 3: the predicted goal configuration X̃_g and sampling biased towards it.
//!
//! γ is an obstacle-free path from the base x_0 to the leader's goal x_ℓ,g (A* on the
//! inflated grid, string-pulled). Its N−1 equal segments γ_k are assigned to the relays by
//! the Hungarian method (cost: distance from the relay to the segment's midpoint), and
//! each is enlarged by d̃_g into the tube X̃_i,g; the leader's region is the δ-ball of its
//! goal (lines 1–3). With probability p_g a sample draws every robot uniformly in its
//! region, otherwise it is a uniform state outside X̃_g (lines 4–8).

use rand::RngExt;
use rand::rngs::StdRng;
use serde::Serialize;

use super::uniform::UniformSampler;
use super::{MAX_REJECTIONS, StateSampler, in_disk};
use crate::Point;
use crate::planner::assignment::hungarian;
use crate::planner::polyline::{distance_to_polyline, point_at, polyline_length, split_polyline};
use crate::planner::ser;

/// One enlarged region X̃_i,g of Alg. 3: the points within `radius_m` of the polyline
/// `segment` (for the leader, `segment` is the single goal point and `radius_m` is δ).
#[derive(Clone, Debug, Serialize)]
pub struct GoalRegion {
    /// Node index (1..=N).
    pub node: usize,
    /// The segment γ_k(i) of the path (or the goal point for the leader).
    #[serde(serialize_with = "ser::points")]
    pub segment: Vec<Point>,
    /// Enlargement d̃_g (δ for the leader), metres.
    pub radius_m: f64,
}

/// The predicted goal configuration X̃_g of Alg. 3.
#[derive(Clone, Debug, Serialize)]
pub struct PredictedGoal {
    /// The obstacle-free path γ from the base to the leader's goal.
    #[serde(serialize_with = "ser::points")]
    pub gamma: Vec<Point>,
    /// One region per robot, in node order.
    pub regions: Vec<GoalRegion>,
}

/// Builds X̃_g (Alg. 3, lines 1–3) from a path γ from the base to the leader's goal.
///
/// `robots` are the current positions x_i,0 (index 0 is node 1), `leader` is 1-based.
pub fn predicted_goal(
    gamma: Vec<Point>,
    robots: &[Point],
    leader: usize,
    goal: Point,
    enlarge_m: f64,
    goal_tolerance_m: f64,
) -> PredictedGoal {
    let n = robots.len();
    let others: Vec<usize> = (1..=n).filter(|&i| i != leader).collect();
    let mut regions = Vec::with_capacity(n);
    if !others.is_empty() {
        let segments = split_polyline(&gamma, others.len());
        let m = others.len();
        let mids: Vec<Point> = segments
            .iter()
            .map(|s| point_at(s, polyline_length(s) / 2.0))
            .collect();
        let mut cost = vec![0.0; m * m];
        for (r, &i) in others.iter().enumerate() {
            for (c, mid) in mids.iter().enumerate() {
                cost[r * m + c] = (robots[i - 1] - mid).norm();
            }
        }
        let assignment = hungarian(&cost, m);
        for (r, &i) in others.iter().enumerate() {
            regions.push(GoalRegion {
                node: i,
                segment: segments[assignment[r]].clone(),
                radius_m: enlarge_m,
            });
        }
    }
    regions.push(GoalRegion {
        node: leader,
        segment: vec![goal],
        radius_m: goal_tolerance_m,
    });
    regions.sort_by_key(|r| r.node);
    PredictedGoal { gamma, regions }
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
        let len = polyline_length(&self.segment);
        point_at(&self.segment, len * rng.random::<f64>())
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
    use crate::world::Bounds;
    use rand::SeedableRng;

    fn bounds() -> Bounds {
        Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        }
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
    #[test]
    fn predicted_goal_assigns_every_relay_once() {
        let gamma = vec![Point::new(0.0, 0.0), Point::new(9.0, 0.0)];
        let robots = [
            Point::new(8.0, 1.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 0.0),
            Point::new(4.0, -1.0),
        ];
        let pg = predicted_goal(gamma, &robots, 3, Point::new(9.0, 0.0), 0.5, 0.3);
        assert_eq!(pg.regions.len(), 4);
        let seg_mid = |node: usize| {
            let r = &pg.regions[node - 1];
            point_at(&r.segment, polyline_length(&r.segment) / 2.0)
        };
        // Segments [0,3], [3,6], [6,9]: robot 2 (x=1) → first, robot 4 (x=4) → middle, robot 1 (x=8) → last.
        assert!((seg_mid(2).x - 1.5).abs() < 1e-9);
        assert!((seg_mid(4).x - 4.5).abs() < 1e-9);
        assert!((seg_mid(1).x - 7.5).abs() < 1e-9);
        assert_eq!(pg.regions[2].segment, vec![Point::new(9.0, 0.0)]);
        assert_eq!(pg.regions[2].radius_m, 0.3);
    }
}
