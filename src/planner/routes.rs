//! Routes from the base to a goal that the chain may be laid along, and their scores
//! (beyond the paper).
//!
//! Alg. 3 lays the relays along one γ, the shortest path from the base x_0 to the goal.
//! Through rooms its corners can outnumber the relays, while a longer corridor with one
//! corner carries the rate. [`Planner::chain_route_choices`] finds up to
//! [`PlannerSettings::chain_routes`](super::PlannerSettings::chain_routes) routes: the
//! shortest, then shortest paths on fields where cells within 1.5 m of the routes found
//! so far cost 3× more, until one keeps to the earlier corridors. Each is scored by
//! eq. (5)'s a_Δ at its chain configuration at the goal. [`Planner::chain_route_options`]
//! keeps the shortest and, when another scores 0.01 more, the best one: the mission
//! search gives each its own start.

use std::sync::Arc;

use nalgebra::DMatrix;

use super::parts::Planner;
use super::polyline;
use super::sampling::chain::{PACK_GAP_M, TakenRoute};
use super::validity::{GeometryChecker, NetworkOracle, flatten};
use crate::Point;
use crate::planner::sampling::chain::ChainMap;

/// Cells this close to an earlier route cost more…
const ROUTE_AVOID_M: f64 = 1.5;
/// …by this factor.
const ROUTE_AVOID_FACTOR: f64 = 3.0;
/// Another route gets a start beside the shortest only with at least this much more a_Δ
/// at the goal.
const ROUTE_MARGIN: f64 = 0.01;

/// One route from the base to a goal that the `chain` sampler may lay the chain along
/// ([`Planner::chain_route_choices`]).
#[derive(Clone, Debug)]
pub struct RouteChoice {
    /// The chain map whose distance field leads along this route.
    pub map: Arc<ChainMap>,
    /// The route, string-pulled, base first (empty when the goal is unreachable).
    pub gamma: Vec<Point>,
    /// The chain configuration at the goal, robot 1 first (empty when unreachable).
    pub chain: Vec<Point>,
    /// eq. (5)'s a_Δ there.
    pub a_delta: f64,
}

impl<G: GeometryChecker + Clone, N: NetworkOracle> Planner<'_, G, N> {
    /// The routes to `goal` that a subtask's searches lay the chain along, each with its
    /// index among [`Planner::chain_route_choices`]: the shortest, then the choice with
    /// the most a_Δ when it has 0.01 more than the shortest. Empty when the chain map
    /// cannot be built. The same for every attempt and seed, and kept per goal.
    pub fn chain_route_options(&mut self, goal: Point, start: &[Point]) -> Vec<TakenRoute> {
        if let Some((_, c)) = self.chain_routes.iter().find(|(g, _)| *g == goal) {
            return c.clone();
        }
        let out = if self.settings.chain_routes == 1 {
            // The shortest route, with no solve.
            self.chain_map().map(|m| vec![(m, 0)]).unwrap_or_default()
        } else {
            let choices = self.chain_route_choices(goal);
            self.network.load(&flatten(start));
            match choices.first() {
                None => Vec::new(),
                Some(plain) => {
                    let best = (1..choices.len())
                        .max_by(|&a, &b| {
                            choices[a]
                                .a_delta
                                .total_cmp(&choices[b].a_delta)
                                .then(b.cmp(&a))
                        })
                        .filter(|&k| choices[k].a_delta > plain.a_delta + ROUTE_MARGIN);
                    std::iter::once(0)
                        .chain(best)
                        .map(|k| (choices[k].map.clone(), k))
                        .collect()
                }
            }
        };
        self.chain_routes.push((goal, out.clone()));
        out
    }

    /// The route of [`Planner::chain_route_options`] with index `k` among them (the last
    /// when there are fewer), or for `k = 0` the shortest, without scoring the others.
    pub fn chain_route(&mut self, goal: Point, start: &[Point], k: usize) -> Option<TakenRoute> {
        if k == 0 {
            return self.chain_map().map(|m| (m, 0));
        }
        let options = self.chain_route_options(goal, start);
        options.get(k).or(options.last()).cloned()
    }

    /// eq. (5)'s a_Δ at the chain configuration at `goal` along route `k` of
    /// [`Planner::chain_route_options`] ([`Planner::chain_route`]), solved on a fork of
    /// the planner's oracle so that its counters do not change; `None` without a chain
    /// there.
    pub fn chain_margin(&mut self, goal: Point, start: &[Point], k: usize) -> Option<f64> {
        let (map, _) = self.chain_route(goal, start, k)?;
        let chain = self.goal_chain(&map, goal)?;
        let mut network = self.network.fork();
        network.load(&flatten(&chain));
        let n1 = chain.len() + 1;
        Some(network.solve(&mut DMatrix::zeros(n1, n1)))
    }

    /// The chain configuration at `goal` along `map`'s route ([`ChainMap::chain_at`]),
    /// robot 1 first; `None` where the route does not reach it.
    fn goal_chain(&self, map: &ChainMap, goal: Point) -> Option<Vec<Point>> {
        let team = &self.world.team;
        let min_spacing = 2.0 * team.radius_m + PACK_GAP_M;
        let n = self.world.n_robots();
        map.chain_at(goal, n, team.leader - 1, min_spacing, self.snap_cells(4))
    }

    /// The routes from the base to `goal` the chain may take, shortest first: each next
    /// one is the shortest path on a field where cells within 1.5 m of the earlier ones
    /// cost 3 times as much, until one keeps to the earlier corridors or
    /// [`PlannerSettings::chain_routes`](super::PlannerSettings::chain_routes) are found.
    /// Each is scored by eq. (5)'s a_Δ at its chain configuration at the goal (before the
    /// goal search, so without randomness): the chain's own score favours the route with
    /// fewer corners, which the team can also reach. Empty when the chain map cannot be
    /// built. Leaves the network loaded at the last configuration scored.
    pub fn chain_route_choices(&mut self, goal: Point) -> Vec<RouteChoice> {
        let Some(plain) = self.chain_map() else {
            return Vec::new();
        };
        let maps = self.route_maps(&plain, goal);
        let chains: Vec<_> = maps.iter().map(|m| self.goal_chain(m, goal)).collect();
        let n = self.world.n_robots();
        let snap = self.snap_cells(4);
        let mut alpha = DMatrix::zeros(n + 1, n + 1);
        maps.into_iter()
            .zip(chains)
            .map(|(map, chain)| {
                let gamma = map.path_from_base(goal, snap).unwrap_or_default();
                let a_delta = chain.as_ref().map_or(f64::NEG_INFINITY, |pts| {
                    self.network.load(&flatten(pts));
                    self.network.solve(&mut alpha)
                });
                RouteChoice {
                    map,
                    gamma,
                    chain: chain.unwrap_or_default(),
                    a_delta,
                }
            })
            .collect()
    }

    /// The chain maps of the routes to `goal`: `plain` (the shortest), then maps that
    /// steer round the routes found so far, until one keeps to the earlier corridors.
    fn route_maps(&self, plain: &Arc<ChainMap>, goal: Point) -> Vec<Arc<ChainMap>> {
        let snap = self.snap_cells(4);
        let mut maps = vec![plain.clone()];
        let mut avoid: Vec<Vec<Point>> = Vec::new();
        if let Some(gamma) = plain.path_from_base(goal, snap) {
            avoid.push(gamma);
        }
        while maps.len() < self.settings.chain_routes && !avoid.is_empty() {
            let alt = plain.avoiding(&avoid, ROUTE_AVOID_M, ROUTE_AVOID_FACTOR);
            let Some(next) = alt.path_from_base(goal, snap) else {
                break;
            };
            if follows_a_route(&avoid, &next) {
                break;
            }
            avoid.push(next);
            maps.push(Arc::new(alt));
        }
        maps
    }
}

/// True when every point of `path` (every 0.5 m) is within [`ROUTE_AVOID_M`] of one of
/// `routes`: it takes the same corridors as a route already found.
fn follows_a_route(routes: &[Vec<Point>], path: &[Point]) -> bool {
    let len = polyline::polyline_length(path);
    let k = (len / 0.5).ceil().max(1.0) as usize;
    routes.iter().any(|p| {
        (0..=k).all(|j| {
            let q = polyline::point_at(path, len * j as f64 / k as f64);
            polyline::distance_to_polyline(p, q) <= ROUTE_AVOID_M
        })
    })
}
