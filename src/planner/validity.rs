//! State and motion validity: the two halves of `X_free = (Y_free)^N \ X_inf` (eq. 8).
//!
//! The planner sees the world through two small interfaces, as OMPL splits a problem into
//! a `StateValidityChecker` and a `MotionValidator`:
//!
//! - [`GeometryChecker`]: the obstacle part `X_obs` plus robot–robot separation. A motion
//!   (a straight joint-space segment) is checked as one swept disk per robot
//!   ([`Map::capsule_is_free`]), so no step tunnels through a thin wall, and robot pairs
//!   are checked exactly along the segment (their relative motion is linear).
//! - [`NetworkOracle`]: the network part `X_inf` (eq. 6). It loads the rate moments
//!   `R̄_ij(x)`, `R̃_ij(x)` of a configuration, evaluates the robust margin of a fixed α in
//!   closed form, and solves eq. (5).
//!
//! Both are traits so that the RRT and EXTEND can be tested on toy problems; [`MapGeometry`]
//! and [`WorldNetwork`] are the implementations on a real [`World`].
//!
//! Configurations are flat slices `[x_1, y_1, x_2, y_2, .., x_N, y_N]` (the base x_0 is
//! fixed and not part of the state).

use std::time::Instant;

use nalgebra::DMatrix;

use crate::Point;
use crate::radio::{LinkGeometry, RadioModel};
use crate::routing::{
    RoutingMethod, RoutingProblem, RoutingSettings, RoutingSolution, RoutingStatus, robust_margin,
};
use crate::world::{Map, World};

/// Position of robot `i` (0-based) in a flat configuration.
#[inline]
pub fn robot(x: &[f64], i: usize) -> Point {
    Point::new(x[2 * i], x[2 * i + 1])
}

/// The obstacle and separation half of validity.
pub trait GeometryChecker {
    /// True when every robot's disk is free and every pair is at least the separation apart.
    fn state_is_free(&mut self, x: &[f64]) -> bool;
    /// True when the straight motion from `a` to `b` is free: swept disks and separation
    /// along the whole segment, endpoints included.
    fn motion_is_free(&mut self, a: &[f64], b: &[f64]) -> bool;
    /// Appends to `out` the robots whose own swept disk from `a` to `b` hits an obstacle
    /// (separation aside). The default knows none, so EXTEND stops instead of freezing.
    fn blocked_robots(&mut self, a: &[f64], b: &[f64], out: &mut Vec<usize>) {
        let _ = (a, b, out);
    }
    /// Why `x` is not free (`None` when it is), for reports.
    fn explain_state(&mut self, x: &[f64]) -> Option<String> {
        (!self.state_is_free(x)).then(|| "configuration not collision free".to_string())
    }
    /// Counters since construction or the last [`reset_counters`](Self::reset_counters)
    /// (the planner's statistics). The default counts nothing.
    fn counters(&self) -> GeometryCounters {
        GeometryCounters::default()
    }
    /// Zeroes the counters.
    fn reset_counters(&mut self) {}
}

/// The network half of validity: `x ∉ X_inf` iff some α has robust margin ≥ 0.
///
/// The margin of α at x is `min_i (ā_i − a_i,min − κ √ã_i)` with `κ = Φ⁻¹(ε)`
/// ([`robust_margin`]); it is ≥ 0 iff
/// `min_i P[a_i(α, x) ≥ a_i,min] ≥ ε` under the Gaussian model, so it is the closed-form
/// reliability test of Alg. 2 (line 5) without evaluating Φ.
pub trait NetworkOracle {
    /// Loads the rate moments of configuration `x`.
    fn load(&mut self, x: &[f64]);
    /// Robust margin of `alpha` at the loaded configuration (≥ 0 means reliable).
    fn margin(&mut self, alpha: &DMatrix<f64>) -> f64;
    /// Solves eq. (5) at the loaded configuration, writing α; returns a_Δ (the margin of
    /// the written α; −∞ when the solver failed outright).
    fn solve(&mut self, alpha: &mut DMatrix<f64>) -> f64;
    /// As [`solve`](Self::solve), for a caller that asks only whether a_Δ reaches
    /// `threshold` (`≥` or `>`): where the optimum is below it the solve may stop as soon
    /// as that is proven, and then writes α = 0 and returns an upper bound on a_Δ* below
    /// `threshold`. Elsewhere it is `solve`. The default solves.
    fn decide(&mut self, alpha: &mut DMatrix<f64>, threshold: f64) -> f64 {
        let _ = threshold;
        self.solve(alpha)
    }
    /// True when the loaded configuration is proven, without a solve, to have no α with
    /// a_Δ ≥ 0, so that [`solve`](Self::solve) would return a negative a_Δ. A caller that
    /// only needs the sign may then skip the solve. The default proves nothing.
    fn proves_infeasible(&mut self) -> bool {
        false
    }
    /// Solves eq. (5) jointly at configurations `a` and `b`: one α whose robust margin
    /// holds at both, the largest smaller one. Writes α and returns that smaller margin;
    /// afterwards the loaded configuration is unspecified. The default has no joint
    /// solve and returns −∞ without touching α.
    fn solve_pair(&mut self, _a: &[f64], _b: &[f64], _alpha: &mut DMatrix<f64>) -> f64 {
        f64::NEG_INFINITY
    }
    /// [`solve_pair`](Self::solve_pair) for a caller that asks only whether the joint
    /// margin reaches `threshold`, stopping as [`decide`](Self::decide) does. The default
    /// solves.
    fn decide_pair(
        &mut self,
        a: &[f64],
        b: &[f64],
        alpha: &mut DMatrix<f64>,
        threshold: f64,
    ) -> f64 {
        let _ = threshold;
        self.solve_pair(a, b, alpha)
    }
    /// Number of network nodes N+1 (α is (N+1)×(N+1)).
    fn n_nodes(&self) -> usize;
    /// (ā_i, ã_i) of eq. (1) for `alpha` at the loaded configuration, nodes 0..=N.
    fn moments(&mut self, alpha: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>);
    /// A second oracle on the same model, with its own workspace and zeroed counters, for
    /// a part of the planner that solves while the RRT holds this one (the chain
    /// sampler's refiner). Results are those of a fresh oracle on the same model.
    fn fork(&self) -> Self
    where
        Self: Sized;
    /// Counters since construction or the last [`reset_counters`](Self::reset_counters)
    /// (the planner's statistics). The default counts nothing.
    fn counters(&self) -> NetworkCounters {
        NetworkCounters::default()
    }
    /// Zeroes the counters.
    fn reset_counters(&mut self) {}
}

/// A flat configuration `[x_1, y_1, .., x_N, y_N]` of robot positions.
pub fn flatten(robots: &[Point]) -> Vec<f64> {
    robots.iter().flat_map(|p| [p.x, p.y]).collect()
}

/// The robot positions of a flat configuration.
pub fn unflatten(x: &[f64]) -> Vec<Point> {
    x.chunks_exact(2).map(|p| Point::new(p[0], p[1])).collect()
}

/// Exact minimum over t ∈ [0, 1] of `|d0 + t (d1 − d0)|`: the closest approach of two
/// robots moving linearly with relative positions d0 (start) and d1 (end).
#[inline]
pub fn min_relative_distance(d0x: f64, d0y: f64, d1x: f64, d1y: f64) -> f64 {
    let (ex, ey) = (d1x - d0x, d1y - d0y);
    let ee = ex * ex + ey * ey;
    let t = if ee > 0.0 {
        (-(d0x * ex + d0y * ey) / ee).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (d0x + t * ex, d0y + t * ey);
    (px * px + py * py).sqrt()
}

/// Exact pairwise separation check along the straight motion a → b (flat configurations).
pub fn motion_keeps_separation(a: &[f64], b: &[f64], separation_m: f64) -> bool {
    let n = a.len() / 2;
    for i in 0..n {
        for j in (i + 1)..n {
            let d = min_relative_distance(
                a[2 * i] - a[2 * j],
                a[2 * i + 1] - a[2 * j + 1],
                b[2 * i] - b[2 * j],
                b[2 * i + 1] - b[2 * j + 1],
            );
            if d < separation_m {
                return false;
            }
        }
    }
    true
}

/// Counters and timers of the geometry checks.
#[derive(Clone, Copy, Debug, Default)]
pub struct GeometryCounters {
    /// Disk or capsule queries against the map.
    pub queries: u64,
    /// Time spent in them (and the separation checks), seconds.
    pub secs: f64,
}

/// [`GeometryChecker`] on a [`Map`]: disks of `radius_m`, separation `2·radius_m`.
#[derive(Clone, Debug)]
pub struct MapGeometry<'m> {
    map: &'m Map,
    radius_m: f64,
    separation_m: f64,
    /// Counters since construction (or the last reset).
    pub counters: GeometryCounters,
}

impl<'m> MapGeometry<'m> {
    /// Robots of radius `radius_m` on `map`, at least `2·radius_m` apart.
    pub fn new(map: &'m Map, radius_m: f64) -> Self {
        Self {
            map,
            radius_m,
            separation_m: 2.0 * radius_m,
            counters: GeometryCounters::default(),
        }
    }
}

impl GeometryChecker for MapGeometry<'_> {
    fn counters(&self) -> GeometryCounters {
        self.counters
    }

    fn reset_counters(&mut self) {
        self.counters = GeometryCounters::default();
    }

    fn state_is_free(&mut self, x: &[f64]) -> bool {
        let t0 = Instant::now();
        let n = x.len() / 2;
        let mut free = true;
        for i in 0..n {
            self.counters.queries += 1;
            if !self.map.disk_is_free(robot(x, i), self.radius_m) {
                free = false;
                break;
            }
        }
        free = free && motion_keeps_separation(x, x, self.separation_m);
        self.counters.secs += t0.elapsed().as_secs_f64();
        free
    }

    fn motion_is_free(&mut self, a: &[f64], b: &[f64]) -> bool {
        let t0 = Instant::now();
        // Separation first: it needs no map query.
        let mut free = motion_keeps_separation(a, b, self.separation_m);
        let n = a.len() / 2;
        for i in 0..n {
            if !free {
                break;
            }
            self.counters.queries += 1;
            let (pa, pb) = (robot(a, i), robot(b, i));
            free = if pa == pb {
                self.map.disk_is_free(pa, self.radius_m)
            } else {
                self.map.capsule_is_free(pa, pb, self.radius_m)
            };
        }
        self.counters.secs += t0.elapsed().as_secs_f64();
        free
    }

    fn blocked_robots(&mut self, a: &[f64], b: &[f64], out: &mut Vec<usize>) {
        let t0 = Instant::now();
        for i in 0..a.len() / 2 {
            let (pa, pb) = (robot(a, i), robot(b, i));
            if pa == pb {
                continue;
            }
            self.counters.queries += 1;
            if !self.map.capsule_is_free(pa, pb, self.radius_m) {
                out.push(i);
            }
        }
        self.counters.secs += t0.elapsed().as_secs_f64();
    }

    fn explain_state(&mut self, x: &[f64]) -> Option<String> {
        let n = x.len() / 2;
        for i in 0..n {
            let p = robot(x, i);
            if !self.map.disk_is_free(p, self.radius_m) {
                return Some(format!(
                    "robot {} at ({:.3}, {:.3}) overlaps an obstacle or leaves the bounds (radius {} m)",
                    i + 1,
                    p.x,
                    p.y,
                    self.radius_m
                ));
            }
        }
        for i in 0..n {
            for j in (i + 1)..n {
                let d = (robot(x, i) - robot(x, j)).norm();
                if d < self.separation_m {
                    return Some(format!(
                        "robots {} and {} are {d:.3} m apart, closer than {} m",
                        i + 1,
                        j + 1,
                        self.separation_m
                    ));
                }
            }
        }
        None
    }
}

/// Counters and timers of the network oracle.
#[derive(Clone, Copy, Debug, Default)]
pub struct NetworkCounters {
    /// Rate-matrix fills (one per loaded configuration).
    pub rate_fills: u64,
    /// Line-of-sight queries those fills made (N(N+1)/2 each).
    pub los_queries: u64,
    /// Time in the fills, seconds.
    pub rate_secs: f64,
    /// Closed-form margin (reliability) checks.
    pub reliability_checks: u64,
    /// Time in them, seconds.
    pub reliability_secs: f64,
    /// Solves of eq. (5).
    pub socp_solves: u64,
    /// Time in them (and in the screens before them), seconds.
    pub socp_secs: f64,
    /// Solves saved because a dual certificate proved the configuration infeasible
    /// ([`NetworkOracle::proves_infeasible`]).
    pub socp_screened: u64,
    /// Decisions ([`NetworkOracle::decide`], [`NetworkOracle::decide_pair`]) that stopped
    /// early, once an iterate's dual bound fell below their threshold (also counted in
    /// `socp_solves`).
    pub socp_stopped: u64,
    /// Joint solves at two configurations ([`NetworkOracle::solve_pair`]), also counted
    /// in `socp_solves`.
    pub pair_solves: u64,
}

impl std::ops::AddAssign for NetworkCounters {
    fn add_assign(&mut self, o: Self) {
        self.rate_fills += o.rate_fills;
        self.los_queries += o.los_queries;
        self.rate_secs += o.rate_secs;
        self.reliability_checks += o.reliability_checks;
        self.reliability_secs += o.reliability_secs;
        self.socp_solves += o.socp_solves;
        self.socp_secs += o.socp_secs;
        self.socp_screened += o.socp_screened;
        self.socp_stopped += o.socp_stopped;
        self.pair_solves += o.pair_solves;
    }
}

/// [`NetworkOracle`] from the radio model of eq. (4) and the routing of eq. (5), with line
/// of sight from any [`LinkGeometry`] (the map, or open space in tests).
///
/// Rate matrices, moments and the routing workspace are allocated once and reused.
pub struct RadioNetwork<'g, L: LinkGeometry + ?Sized> {
    links: &'g L,
    radio: RadioModel,
    routing: RoutingProblem,
    method: RoutingMethod,
    a_min: Vec<f64>,
    eps: f64,
    kappa: f64,
    nodes: Vec<Point>,
    rbar: DMatrix<f64>,
    rvar: DMatrix<f64>,
    /// The first configuration's rates during a joint solve.
    pair_rbar: DMatrix<f64>,
    pair_rvar: DMatrix<f64>,
    abar: Vec<f64>,
    avar: Vec<f64>,
    solution: RoutingSolution,
    /// Counters since construction (or the last reset).
    pub counters: NetworkCounters,
}

/// The network oracle of a [`World`].
pub type WorldNetwork<'w> = RadioNetwork<'w, Map>;

impl<'w> RadioNetwork<'w, Map> {
    /// The oracle of `world` with routing `method` and solver `settings`.
    pub fn new(world: &'w World, method: RoutingMethod, settings: RoutingSettings) -> Self {
        Self::with_radio(
            world,
            RadioModel::new(world.radio.clone()),
            method,
            settings,
        )
    }

    /// As [`new`](Self::new), with `radio` in place of the one `world.radio` describes
    /// (e.g. a model learned from measurements).
    pub fn with_radio(
        world: &'w World,
        radio: RadioModel,
        method: RoutingMethod,
        settings: RoutingSettings,
    ) -> Self {
        Self::from_parts(
            &world.map,
            radio,
            world.team.base,
            world.n_robots(),
            world.a_min(),
            world.requirements.confidence,
            method,
            settings,
        )
    }
}

impl<'g, L: LinkGeometry + ?Sized> RadioNetwork<'g, L> {
    /// The robust margin of `alpha` at the loaded configuration, in the variance form of
    /// the routing settings.
    fn margin_of(&self, alpha: &DMatrix<f64>) -> f64 {
        robust_margin(
            alpha,
            &self.rbar,
            &self.rvar,
            self.routing.settings().variance,
            &self.a_min,
            self.kappa,
        )
    }

    /// Solves eq. (5) at the loaded configuration to the optimum, or with a `threshold`
    /// only until it is known whether a_Δ* reaches it ([`NetworkOracle::decide`]).
    fn solve_to(&mut self, alpha: &mut DMatrix<f64>, threshold: Option<f64>) -> f64 {
        let t0 = Instant::now();
        let (rbar, rvar, a_min, eps) = (&self.rbar, &self.rvar, &self.a_min, self.eps);
        let (routing, method, out) = (&mut self.routing, self.method, &mut self.solution);
        let solved = match threshold {
            Some(t) => routing.decide_into(method, rbar, rvar, a_min, eps, t, out),
            None => routing.solve_into(method, rbar, rvar, a_min, eps, out),
        };
        // The inputs come from the radio model and a validated world: an error here is a
        // numerical accident, treated as "no routing found".
        let ok = solved.is_ok();
        if ok {
            alpha.copy_from(&self.solution.alpha);
        }
        self.counters.socp_solves += 1;
        let below = ok && self.solution.status == RoutingStatus::Below;
        self.counters.socp_stopped += u64::from(below);
        self.counters.socp_secs += t0.elapsed().as_secs_f64();
        // The certificate is the margin of the returned α itself, whatever the solver
        // status said: that is what EXTEND and execution rely on. A decision that stopped
        // returns its bound, below the threshold.
        if below {
            self.solution.a_delta
        } else if ok {
            self.margin_of(alpha)
        } else {
            f64::NEG_INFINITY
        }
    }

    /// An oracle for `n` robots and the base at `base`, requirements `a_min` (nodes 0..=N)
    /// and confidence `eps`.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        links: &'g L,
        radio: RadioModel,
        base: Point,
        n: usize,
        a_min: Vec<f64>,
        eps: f64,
        method: RoutingMethod,
        settings: RoutingSettings,
    ) -> Self {
        let n1 = n + 1;
        let nodes = vec![base; n1];
        Self {
            links,
            radio,
            routing: RoutingProblem::new(n, settings),
            method,
            a_min,
            eps,
            kappa: crate::stats::norm_ppf(eps),
            nodes,
            rbar: DMatrix::zeros(n1, n1),
            rvar: DMatrix::zeros(n1, n1),
            pair_rbar: DMatrix::zeros(n1, n1),
            pair_rvar: DMatrix::zeros(n1, n1),
            abar: vec![0.0; n1],
            avar: vec![0.0; n1],
            solution: RoutingSolution::empty(n),
            counters: NetworkCounters::default(),
        }
    }

    /// The loaded R̄.
    pub fn rbar(&self) -> &DMatrix<f64> {
        &self.rbar
    }

    /// The loaded R̃.
    pub fn rvar(&self) -> &DMatrix<f64> {
        &self.rvar
    }

    /// Requirements a_i,min (nodes 0..=N).
    pub fn a_min(&self) -> &[f64] {
        &self.a_min
    }

    /// The routing method in use.
    pub fn method(&self) -> RoutingMethod {
        self.method
    }

    /// (ā_i, ã_i) of `alpha` at the loaded configuration (nodes 0..=N).
    pub fn moments(&mut self, alpha: &DMatrix<f64>) -> (&[f64], &[f64]) {
        crate::routing::end_to_end_moments(
            alpha,
            &self.rbar,
            &self.rvar,
            self.routing.settings().variance,
            &mut self.abar,
            &mut self.avar,
        );
        (&self.abar, &self.avar)
    }
}

impl<L: LinkGeometry + ?Sized> NetworkOracle for RadioNetwork<'_, L> {
    fn moments(&mut self, alpha: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
        let (abar, avar) = RadioNetwork::moments(self, alpha);
        (abar.to_vec(), avar.to_vec())
    }

    fn fork(&self) -> Self {
        Self::from_parts(
            self.links,
            self.radio.clone(),
            self.nodes[0],
            self.nodes.len() - 1,
            self.a_min.clone(),
            self.eps,
            self.method,
            self.routing.settings().clone(),
        )
    }

    fn counters(&self) -> NetworkCounters {
        self.counters
    }

    fn reset_counters(&mut self) {
        self.counters = NetworkCounters::default();
    }

    fn load(&mut self, x: &[f64]) {
        let t0 = Instant::now();
        for (i, node) in self.nodes.iter_mut().skip(1).enumerate() {
            *node = robot(x, i);
        }
        self.radio
            .fill_matrices(self.links, &self.nodes, &mut self.rbar, &mut self.rvar);
        let n1 = self.nodes.len() as u64;
        self.counters.rate_fills += 1;
        self.counters.los_queries += n1 * (n1 - 1) / 2;
        self.counters.rate_secs += t0.elapsed().as_secs_f64();
    }

    fn margin(&mut self, alpha: &DMatrix<f64>) -> f64 {
        let t0 = Instant::now();
        let m = self.margin_of(alpha);
        self.counters.reliability_checks += 1;
        self.counters.reliability_secs += t0.elapsed().as_secs_f64();
        m
    }

    fn solve(&mut self, alpha: &mut DMatrix<f64>) -> f64 {
        self.solve_to(alpha, None)
    }

    fn decide(&mut self, alpha: &mut DMatrix<f64>, threshold: f64) -> f64 {
        self.solve_to(alpha, Some(threshold))
    }

    fn proves_infeasible(&mut self) -> bool {
        if self.method != RoutingMethod::Robust {
            // Certificates bound the robust SOCP; the baselines keep their own solves
            // so that the ablations measure them unchanged.
            return false;
        }
        let t0 = Instant::now();
        let proven = self
            .routing
            .proves_infeasible(&self.rbar, &self.rvar, &self.a_min, self.eps);
        if proven {
            self.counters.socp_screened += 1;
        }
        self.counters.socp_secs += t0.elapsed().as_secs_f64();
        proven
    }

    fn solve_pair(&mut self, a: &[f64], b: &[f64], alpha: &mut DMatrix<f64>) -> f64 {
        self.pair_to(a, b, alpha, None)
    }

    fn decide_pair(
        &mut self,
        a: &[f64],
        b: &[f64],
        alpha: &mut DMatrix<f64>,
        threshold: f64,
    ) -> f64 {
        self.pair_to(a, b, alpha, Some(threshold))
    }

    fn n_nodes(&self) -> usize {
        self.nodes.len()
    }
}

impl<L: LinkGeometry + ?Sized> RadioNetwork<'_, L> {
    /// The joint solve at `a` and `b`, to the optimum or with a `threshold` as
    /// [`NetworkOracle::decide_pair`].
    fn pair_to(
        &mut self,
        a: &[f64],
        b: &[f64],
        alpha: &mut DMatrix<f64>,
        threshold: Option<f64>,
    ) -> f64 {
        if self.method != RoutingMethod::Robust {
            // The baselines keep Alg. 2's single-state solves.
            return f64::NEG_INFINITY;
        }
        self.load(a);
        std::mem::swap(&mut self.rbar, &mut self.pair_rbar);
        std::mem::swap(&mut self.rvar, &mut self.pair_rvar);
        self.load(b);
        let t0 = Instant::now();
        let (first, second) = ((&self.pair_rbar, &self.pair_rvar), (&self.rbar, &self.rvar));
        let (routing, a_min, out) = (&mut self.routing, &self.a_min, &mut self.solution);
        let solved = match threshold {
            Some(t) => routing.decide_pair_into(first, second, a_min, self.eps, t, out),
            None => routing.solve_pair_into(first, second, a_min, self.eps, out),
        };
        let below = solved.is_ok() && self.solution.status == RoutingStatus::Below;
        self.counters.socp_stopped += u64::from(below);
        self.counters.socp_solves += 1;
        self.counters.pair_solves += 1;
        self.counters.socp_secs += t0.elapsed().as_secs_f64();
        if solved.is_err() {
            return f64::NEG_INFINITY;
        }
        alpha.copy_from(&self.solution.alpha);
        self.solution.a_delta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_approach_of_crossing_robots_is_zero() {
        // Robot 1 goes (0,0)→(2,0), robot 2 goes (2,0)→(0,0): they meet at t = 1/2.
        let a = [0.0, 0.0, 2.0, 0.0];
        let b = [2.0, 0.0, 0.0, 0.0];
        assert!(!motion_keeps_separation(&a, &b, 0.1));
        // Parallel motion keeps the distance.
        let b2 = [0.0, 1.0, 2.0, 1.0];
        assert!(motion_keeps_separation(&a, &b2, 1.99));
        assert!(!motion_keeps_separation(&a, &b2, 2.01));
    }

    #[test]
    fn closest_approach_matches_dense_sampling() {
        let cases = [
            (1.0, 2.0, -3.0, 0.5),
            (0.3, -0.2, 0.3, -0.2),
            (5.0, 5.0, 4.0, 6.0),
        ];
        for (ax, ay, bx, by) in cases {
            let exact = min_relative_distance(ax, ay, bx, by);
            let dense = (0..=10_000)
                .map(|k| {
                    let t = k as f64 / 10_000.0;
                    let (x, y) = (ax + t * (bx - ax), ay + t * (by - ay));
                    (x * x + y * y).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((exact - dense).abs() < 1e-3, "{exact} vs {dense}");
            assert!(exact <= dense + 1e-12);
        }
    }
}
