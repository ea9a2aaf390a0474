//! Chain guidance: RANDOMSTATE biased along a predicted *motion* of the relay chain
//! (beyond the paper; `docs/planner.md` says what each part buys, with measurements).
//!
//! Alg. 3 predicts only where the team should end: X̃_g, the relays spread over γ, the
//! obstacle-free path from the base x_0 to the leader's goal x_ℓ,g. Between x_init and X̃_g
//! the RRT is on its own, and in a building of rooms and corridors the straight joint-space
//! walk from the current team towards X̃_g drives relays into walls; at high a_min the
//! search then spends its budget growing 10⁴–10⁵ nodes around the start.
//!
//! The chain sampler predicts the whole motion instead. Let π be a shortest obstacle-free
//! path of the leader from x_ℓ,init to x_ℓ,g, and for a point q of π let γ(q) be the
//! shortest path from x_0 to q. The *chain configuration* C(q) puts the leader at q and the
//! relays of ranks r = 1..N−1 on γ(q): one at each corner of γ(q), so that every hop is
//! in line of sight, and the others spread over its straight pieces so that the longest
//! hop is as short as possible ([`corner_slots`]). Where γ(q) has more corners than
//! relays, relay r sits at arc length `r·|γ(q)|/N` (N equal links). Where γ(q) is too short
//! for N − 1 relays spaced by 2·radius + 0.3 m, relays are packed back from the leader and
//! the ones that do not fit hold their start positions. Ranks are fixed per subtask by the
//! Hungarian method on the distances of the start positions to their slots at the start
//! and at the goal.
//!
//! Three guides are drawn from, in equal shares:
//! - C(q), on γ(q) from the base's distance field;
//! - the *leash*: the relays on the team's current chain Γ_0 (base, then the robots in rank
//!   order, joined by grid paths) extended by π up to q and string-pulled, so the chain
//!   stays in the corridors it is in;
//! - the *transfer*: every robot at the same fraction of its own shortest path from its
//!   start to its slot in C(x_ℓ,g).
//!
//! Besides π, a *retract-and-extend* route takes the leader back along Γ_0 to where it
//! parts from γ(x_ℓ,g), then out along γ(x_ℓ,g). When the team's chain lies in other
//! corridors than the goal's chain, following π would stretch the chain over both, and
//! this route keeps it short.
//!
//! With probability `chain_bias` a sample is a guide's configuration at a point of a route
//! (picked at random), with every robot displaced uniformly in a disk of radius at most
//! `chain_spread_m` (kept in free cells). Otherwise the sample comes from Alg. 3's
//! sampler, so the search keeps its goal bias and its uniform exploration, and with them
//! probabilistic completeness. The point is drawn in a window around the route's
//! *frontier*, from 1 m behind to 2 m ahead of the farthest point of the route that the
//! leader of any tree node has reached (within 1 m of the route). The tree thus follows
//! the chain's motion around corners, one short verified EXTEND at a time. Configurations
//! with a low a_Δ are improved first by a [`Refiner`].
//!
//! Besides samples, the sampler makes *pushes* ([`StateSampler::direct`], share
//! `chain_push` of the iterations). NEAREST in R^{2N} rarely picks a node at the frontier;
//! a push does: it extends one of the last 48 tree nodes whose leader reached the route
//! within 1 m of its frontier (in line of sight of the route, so a leader in the room
//! beside a corridor does not count) towards a guide stop 0.25–1.5 m ahead. Half the
//! pushes aim at the guide configuration itself; the other half are *following* steps:
//! the relays are assigned to the guide's relay slots afresh (Hungarian method on the
//! distance, 10 m extra per wall in between, so the nearest relay takes a new corner) and
//! each moves at most 0.5 m towards its slot, straight or along a grid route around the
//! walls; the targets are pushed apart to 2·radius + 0.1 m; and the leader moves on along
//! the route only while no relay lags more than 1.5 m behind its slot, so relays reach a
//! corner before the leader turns it.
//!
//! Refined stops are continuous along a route: the configuration of the neighbouring
//! stop, with the leader moved, is kept while its a_Δ ≥ 0.02 and climbed from first
//! otherwise, so consecutive stops differ by the leader's step and a few relay moves.
//! A climb judges each relay move by the margin of a fixed α (a lower bound of a_Δ, one
//! rate fill) and re-solves eq. (5) every 10 moves.
//!
//! The goal configuration x_g roots the planner's goal tree
//! ([`StateSampler::goal_config`], [`GoalTree`](crate::planner::rrt::GoalTree)), and pushes near
//! the goal aim at it. It comes from a stronger search ([`search_goal`]): moves of one
//! or two robots, the leader included (within half the goal tolerance), from metres down
//! to centimetres, each judged by a solve of eq. (5). Where the chain at a far goal is
//! infeasible, the climb's fixed-α judgement cannot see the way out, and the goal tree
//! was never rooted.
//!
//! γ(q) comes from one Dijkstra field from the base ([`DistanceField`](crate::planner::grid::DistanceField)), computed once per
//! world on a grid inflated by the radius plus a clearance, so relays are not guided along
//! the walls. The planner may hand the sampler a field that steers round the shortest
//! route to the goal instead ([`ChainMap::avoiding`]), when the chain configuration
//! [`ChainMap::chain_at`] the goal on that other route has more a_Δ; γ(q) then follows the
//! other corridors for every q. The guides are computed lazily, for the stops of a route
//! (every 0.25 m) that are sampled.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use rand::RngExt;
use rand::rngs::StdRng;

use crate::Point;
use crate::planner::sampling::{StateSampler, in_disk};
use crate::planner::validity::{
    GeometryChecker, MapGeometry, NetworkCounters, NetworkOracle, WorldNetwork,
};
use crate::planner::{assignment, grid, polyline};
use crate::world::{Map, OccupancyGrid};

pub mod map;
pub mod refine;

pub use map::{ChainMap, PACK_GAP_M, TakenRoute, corner_slots};
use map::{rank_slots, slot_of_rank};
use refine::{GOAL_CLIMBS, REFINE_BELOW};
pub use refine::{Refiner, search_goal};

/// Spacing of the stops along π at which C(q) is computed, metres.
const STOP_SPACING_M: f64 = 0.25;
/// The frontier window: from this far behind the frontier…
const BEHIND_M: f64 = 1.0;
/// …to this far ahead, metres.
const AHEAD_M: f64 = 2.0;
/// A leader farther than this from π does not move the frontier, metres.
const ON_ROUTE_M: f64 = 1.0;
/// A following push moves each relay at most this far towards its guide slot, metres…
const FOLLOW_M: f64 = 0.5;
/// …with this much noise, metres.
const FOLLOW_NOISE_M: f64 = 0.15;
/// A wall between a relay and a slot counts as this much extra distance in the
/// assignment of a following push, metres.
const WALL_COST_M: f64 = 10.0;
/// A following push holds the leader while a relay is farther than this from its slot,
/// metres.
const LAG_M: f64 = 1.5;
/// Push origins kept per route.
const CANDIDATES: usize = 48;
/// A push aims this far ahead of the frontier, at least…
const PUSH_MIN_M: f64 = 0.25;
/// …and at most, metres.
const PUSH_MAX_M: f64 = 1.5;

/// RANDOMSTATE along the chain's predicted motion; see the module docs.
pub struct ChainSampler<'w, S, G = MapGeometry<'w>, N = WorldNetwork<'w>> {
    inner: S,
    map: Arc<ChainMap>,
    /// The leader's routes: π, and the retract-and-extend route when it differs.
    routes: Vec<Route>,
    /// The route of the sample being drawn.
    active: usize,
    /// Rank of each robot (0 for the leader).
    rank: Vec<usize>,
    leader: usize,
    start: Vec<Point>,
    p_chain: f64,
    p_push: f64,
    spread_m: f64,
    /// Solves [`search_goal`] may spend on x_g (0: the stops' hill climb instead).
    goal_solves: usize,
    /// How far x_g's leader may move from the goal in [`search_goal`], metres.
    goal_slack_m: f64,
    min_spacing_m: f64,
    snap: usize,
    refiner: Option<Refiner<G, N>>,
    refine_secs: f64,
    walls: Option<&'w Map>,
    /// Grid routes of relays to their slots around walls, by (robot, route, stop).
    detours: HashMap<(usize, usize, usize), Vec<Point>>,
    /// Per robot: its path from its start to its slot at the goal, and its length.
    transfer: Option<Vec<(Vec<Point>, f64)>>,
    /// Γ_0: base, then the team in rank order joined by grid paths, ending at the leader.
    leash: Vec<Point>,
}

/// A tree node near a route's frontier.
struct Candidate {
    /// Arc length of its leader's projection on the route, metres.
    s: f64,
    node: usize,
    x: Vec<f64>,
}

/// One route of the leader, with its frontier and its lazily computed guide stops.
struct Route {
    pts: Vec<Point>,
    len: f64,
    frontier_m: f64,
    /// Tree nodes whose leader is on the route within [`BEHIND_M`] of the frontier: the
    /// origins of pushes.
    candidates: Vec<Candidate>,
    /// C(q) per stop, computed on first use.
    stops: Vec<Option<Vec<Point>>>,
    /// The leash chain per stop, computed on first use.
    leash_stops: Vec<Option<Vec<Point>>>,
}

impl Route {
    fn new(pts: Vec<Point>, x0: Vec<f64>) -> Self {
        let len = polyline::polyline_length(&pts);
        let n_stops = (len / STOP_SPACING_M).ceil() as usize + 1;
        Self {
            pts,
            len,
            frontier_m: 0.0,
            candidates: vec![Candidate {
                s: 0.0,
                node: 0,
                x: x0,
            }],
            stops: vec![None; n_stops],
            leash_stops: vec![None; n_stops],
        }
    }
}

impl<'w, S: StateSampler, G: GeometryChecker, N: NetworkOracle> ChainSampler<'w, S, G, N> {
    /// Guides the team from `start` (index 0 is node 1; `leader` 1-based) to `goal`,
    /// mixing chain samples (probability `p_chain`) with `inner`'s. `None` when the leader
    /// has no route to the goal on the chain map.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        inner: S,
        map: Arc<ChainMap>,
        start: &[Point],
        leader: usize,
        goal: Point,
        radius_m: f64,
        p_chain: f64,
        spread_m: f64,
    ) -> Option<Self> {
        let leader = leader - 1;
        let snap = ((2.0 * radius_m / map.grid.resolution_m).ceil() as usize) + 4;
        let route = grid::grid_route(&map.grid, start[leader], goal, snap)?;
        let min_spacing_m = 2.0 * radius_m + PACK_GAP_M;
        let n = start.len();
        // γ(x_ℓ,g) serves both the ranks and the retract-and-extend route.
        let goal_gamma = map.path_from_base(goal, snap);
        // Ranks by the Hungarian method: cost of robot i at rank r = distance to the
        // rank-r slot at the start plus at the goal (a slot that does not fit counts as
        // the base).
        let others: Vec<usize> = (0..n).filter(|&i| i != leader).collect();
        let m = others.len();
        let mut rank = vec![0; n];
        if m > 0 {
            let ends = [
                (start[leader], map.path_from_base(start[leader], snap)),
                (goal, goal_gamma.clone()),
            ];
            let mut slot_at = Vec::with_capacity(2);
            for (q, gamma) in ends {
                let gamma = gamma.unwrap_or_else(|| vec![map.base, q]);
                let slots: Vec<Point> = (1..=m)
                    .map(|r| slot_of_rank(&gamma, r, n, min_spacing_m).unwrap_or(map.base))
                    .collect();
                slot_at.push(slots);
            }
            let mut cost = vec![0.0; m * m];
            for (row, &i) in others.iter().enumerate() {
                for col in 0..m {
                    cost[row * m + col] =
                        (start[i] - slot_at[0][col]).norm() + (start[i] - slot_at[1][col]).norm();
                }
            }
            for (row, col) in assignment::hungarian(&cost, m).into_iter().enumerate() {
                rank[others[row]] = col + 1;
            }
        }
        let mut order: Vec<usize> = others.clone();
        order.sort_by_key(|&i| rank[i]);
        order.push(leader);
        let mut leash = vec![map.base];
        for &i in &order {
            let from = *leash.last().expect("non-empty");
            match grid::grid_route(&map.grid, from, start[i], snap) {
                Some(p) => leash.extend_from_slice(&p[1..]),
                None => leash.push(start[i]),
            }
        }
        // Retract and extend: back along the team's chain to where it parts from γ(x_ℓ,g),
        // then out along γ(x_ℓ,g). When the chain is in other corridors than the goal's
        // chain, the straight route would stretch it over both; this one keeps it short.
        let x0: Vec<f64> = start.iter().flat_map(|p| [p.x, p.y]).collect();
        let mut routes = vec![Route::new(route, x0.clone())];
        if let Some(gamma) = goal_gamma {
            let len = polyline::polyline_length(&gamma);
            let mut shared = 0.0;
            while shared + STOP_SPACING_M <= len
                && polyline::distance_to_polyline(
                    &leash,
                    polyline::point_at(&gamma, shared + STOP_SPACING_M),
                ) <= ON_ROUTE_M
            {
                shared += STOP_SPACING_M;
            }
            let junction = polyline::point_at(&gamma, shared);
            let back = grid::grid_route(&map.grid, start[leader], junction, snap);
            if let Some(mut back) = back
                && polyline::polyline_length(&back) > AHEAD_M
                && len - shared > AHEAD_M
            {
                let mut acc = 0.0;
                for w in gamma.windows(2) {
                    acc += (w[1] - w[0]).norm();
                    if acc > shared {
                        back.push(w[1]);
                    }
                }
                back.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
                routes.push(Route::new(back, x0.clone()));
            }
        }
        Some(Self {
            inner,
            map,
            routes,
            active: 0,
            rank,
            leader,
            start: start.to_vec(),
            p_chain,
            p_push: 0.0,
            spread_m,
            goal_solves: 0,
            goal_slack_m: 0.0,
            min_spacing_m,
            snap,
            refiner: None,
            refine_secs: 0.0,
            walls: None,
            detours: HashMap::new(),
            transfer: None,
            leash,
        })
    }

    /// Counts a leader on a route only when `map` has no obstacle between it and the route.
    pub fn with_walls(mut self, map: &'w Map) -> Self {
        self.walls = Some(map);
        self
    }

    /// Refines every chain configuration whose a_Δ is low with `refiner`.
    pub fn with_refiner(mut self, refiner: Refiner<G, N>) -> Self {
        self.refiner = Some(refiner);
        self
    }

    /// With probability `p_push`, an RRT iteration is a *push* instead of a sample: the
    /// tree node at a route's frontier is extended towards a guide configuration 0.25–1.5 m
    /// ahead on that route ([`StateSampler::direct`]).
    pub fn with_push(mut self, p_push: f64) -> Self {
        self.p_push = p_push;
        self
    }

    /// Finds x_g by [`search_goal`] with up to `solves` solves of eq. (5), its leader
    /// within `slack_m` of the goal. Without it (or with 0 solves), x_g is hill-climbed
    /// like a guide stop.
    pub fn with_goal_search(mut self, solves: usize, slack_m: f64) -> Self {
        self.goal_solves = solves;
        self.goal_slack_m = slack_m;
        self
    }

    /// The farthest arc length of π reached so far, metres.
    pub fn frontier_m(&self) -> f64 {
        self.routes[0].frontier_m
    }

    /// C(π(s_k)) at stop k, refined when a refiner is set.
    fn stop(&mut self, k: usize, rng: &mut StdRng) -> &[Point] {
        let r = self.active;
        if self.routes[r].stops[k].is_none() {
            let s = (k as f64 * STOP_SPACING_M).min(self.routes[r].len);
            let q = polyline::point_at(&self.routes[r].pts, s);
            let gamma = self
                .map
                .path_from_base(q, self.snap)
                .unwrap_or_else(|| vec![self.map.base, q]);
            let nb = neighbour(&self.routes[r].stops, k);
            let pts = self.slots_on(&gamma, q, nb, rng);
            self.routes[r].stops[k] = Some(pts);
        }
        self.routes[r].stops[k].as_deref().expect("just computed")
    }

    /// The leash chain at stop k: relays on the team's current chain Γ_0 extended by π up
    /// to stop k, string-pulled (so the chain keeps the corridors it is in).
    fn leash_stop(&mut self, k: usize, rng: &mut StdRng) -> Vec<Point> {
        let r = self.active;
        if self.routes[r].leash_stops[k].is_none() {
            let s = (k as f64 * STOP_SPACING_M).min(self.routes[r].len);
            let q = polyline::point_at(&self.routes[r].pts, s);
            let mut path = self.leash.clone();
            let mut acc = 0.0;
            for w in self.routes[r].pts.windows(2) {
                let l = (w[1] - w[0]).norm();
                if acc + l >= s {
                    break;
                }
                acc += l;
                path.push(w[1]);
            }
            path.push(q);
            path.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
            let gamma = grid::shorten(&self.map.grid, &path);
            let nb = neighbour(&self.routes[r].leash_stops, k);
            let pts = self.slots_on(&gamma, q, nb, rng);
            self.routes[r].leash_stops[k] = Some(pts);
        }
        self.routes[r].leash_stops[k]
            .clone()
            .expect("just computed")
    }

    /// The team's slots on the chain path `gamma` (base first) with the leader at `q`,
    /// refined when a refiner is set.
    fn slots_on(
        &mut self,
        gamma: &[Point],
        q: Point,
        neighbour: Option<Vec<Point>>,
        rng: &mut StdRng,
    ) -> Vec<Point> {
        let n = self.rank.len();
        // A relay at every corner keeps each hop in line of sight.
        let slots = rank_slots(gamma, n, self.min_spacing_m);
        let mut pts: Vec<Point> = (0..n)
            .map(|i| {
                if i == self.leader {
                    q
                } else {
                    slots[self.rank[i] - 1].unwrap_or(self.start[i])
                }
            })
            .collect();
        if let Some(refiner) = &mut self.refiner {
            let t0 = Instant::now();
            let mut x: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
            let nb: Option<Vec<f64>> = neighbour.map(|pts| {
                let mut y: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
                y[2 * self.leader] = q.x;
                y[2 * self.leader + 1] = q.y;
                y
            });
            refiner.refine(&mut x, nb.as_deref(), self.leader, rng);
            pts = x.chunks_exact(2).map(|p| Point::new(p[0], p[1])).collect();
            self.refine_secs += t0.elapsed().as_secs_f64();
        }
        pts
    }
}

impl<S: StateSampler, G: GeometryChecker, N: NetworkOracle> StateSampler
    for ChainSampler<'_, S, G, N>
{
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        if rng.random::<f64>() >= self.p_chain {
            self.inner.sample(rng, out);
            return;
        }
        self.active = rng.random_range(0..self.routes.len());
        let route = &self.routes[self.active];
        let lo = (route.frontier_m - BEHIND_M).max(0.0);
        let hi = (route.frontier_m + AHEAD_M).min(route.len);
        let s = lo + (hi - lo) * rng.random::<f64>();
        let k = ((s / STOP_SPACING_M).round() as usize).min(route.stops.len() - 1);
        let route_len = route.len;
        // A radius uniform in [0, spread]: more samples near the slot than a uniform disk.
        let spread = self.spread_m * rng.random::<f64>();
        // Copy the guide's configuration out, then draw around it; admission is by the
        // chain map's cells.
        let guide = rng.random::<f64>();
        let slots = if guide < 1.0 / 3.0 && self.active == 0 {
            let t = if route_len > 0.0 { s / route_len } else { 1.0 };
            self.transfer_at(t, rng)
        } else if guide < 2.0 / 3.0 {
            self.leash_stop(k, rng)
        } else {
            self.stop(k, rng).to_vec()
        };
        scatter(&self.map.grid, rng, &slots, spread, out);
    }

    fn observe(&mut self, node: usize, x: &[f64]) {
        self.inner.observe(node, x);
        let l = self.leader;
        let p = Point::new(x[2 * l], x[2 * l + 1]);
        for route in &mut self.routes {
            // Only the stretch near the frontier counts: a route may pass the same place
            // twice (out and back), and a leader there must not jump its frontier ahead.
            let window = (
                route.frontier_m - BEHIND_M,
                route.frontier_m + 2.0 * AHEAD_M,
            );
            let (s, d) = project(&route.pts, p, window);
            if d > ON_ROUTE_M || s < route.frontier_m - BEHIND_M {
                continue;
            }
            // Near the route is not on it when a wall is in between (a leader in the
            // room beside a corridor).
            if let Some(map) = self.walls
                && map.obstacles_between(p, polyline::point_at(&route.pts, s)) > 0
            {
                continue;
            }
            route.frontier_m = route.frontier_m.max(s);
            let lo = route.frontier_m - BEHIND_M;
            route.candidates.retain(|c| c.s >= lo);
            let c = Candidate {
                s,
                node,
                x: x.to_vec(),
            };
            if route.candidates.len() < CANDIDATES {
                route.candidates.push(c);
            } else if let Some(worst) = (0..CANDIDATES)
                .min_by(|&i, &j| route.candidates[i].s.total_cmp(&route.candidates[j].s))
                .filter(|&i| route.candidates[i].s < s)
            {
                route.candidates[worst] = c;
            }
        }
    }

    fn goal_config(&mut self, rng: &mut StdRng) -> Option<Vec<f64>> {
        self.active = 0;
        let last = self.routes[0].stops.len() - 1;
        let pts = self.stop(last, rng).to_vec();
        let mut x: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
        // x_g roots a whole tree: worth a search by solves, not a guide stop's climb.
        if let Some(r) = &mut self.refiner {
            let t0 = Instant::now();
            if self.goal_solves == 0 {
                let mut a = r.score(&x);
                for _ in 0..GOAL_CLIMBS {
                    if a >= REFINE_BELOW {
                        break;
                    }
                    a = r.climb(&mut x, a, self.leader, rng);
                }
            } else {
                search_goal(
                    &mut r.geometry,
                    &mut r.network,
                    &mut r.alpha,
                    &mut x,
                    self.leader,
                    self.goal_slack_m,
                    self.goal_solves,
                    REFINE_BELOW,
                    rng,
                );
            }
            self.refine_secs += t0.elapsed().as_secs_f64();
        }
        // Pushes near the goal aim at x_g from now on.
        let pts: Vec<Point> = x.chunks_exact(2).map(|p| Point::new(p[0], p[1])).collect();
        for route in &mut self.routes {
            if let Some(stop) = route.stops.last_mut() {
                *stop = Some(pts.clone());
            }
        }
        Some(x)
    }

    fn oracle_work(&self) -> (NetworkCounters, f64) {
        (
            self.refiner
                .as_ref()
                .map(Refiner::counters)
                .unwrap_or_default(),
            self.refine_secs,
        )
    }

    fn direct(&mut self, rng: &mut StdRng, out: &mut [f64]) -> Option<usize> {
        if self.p_push <= 0.0 || rng.random::<f64>() >= self.p_push {
            return None;
        }
        self.active = rng.random_range(0..self.routes.len());
        let route = &self.routes[self.active];
        let c = rng.random_range(0..route.candidates.len());
        let (from_s, node) = (route.candidates[c].s, route.candidates[c].node);
        let follow = rng.random::<f64>() < 0.5;
        let ahead = PUSH_MIN_M + (PUSH_MAX_M - PUSH_MIN_M) * rng.random::<f64>();
        let s = (from_s + ahead).min(route.len);
        let k = ((s / STOP_SPACING_M).round() as usize).min(route.stops.len() - 1);
        let slots = if rng.random::<f64>() < 0.5 {
            self.stop(k, rng).to_vec()
        } else {
            self.leash_stop(k, rng)
        };
        if follow {
            // A short step of the frontier node itself: the leader on along the route,
            // each relay at most FOLLOW_M towards its guide slot (plus a little noise),
            // so the EXTEND is short and the relays drift onto the chain.
            let route = &self.routes[self.active];
            let q = polyline::point_at(&route.pts, s);
            let x = route.candidates[c].x.clone();
            let at = |i: usize| Point::new(x[2 * i], x[2 * i + 1]);
            // Relays go to the guide's relay slots by a fresh assignment from where they
            // are, not by the subtask's fixed ranks: the nearest relay takes a corner
            // instead of one that would have to pass the others.
            let (relays, assignment, cost) = self.assign(&x, &slots);
            let m = relays.len();
            // The leader waits while a relay lags far behind its slot, so the relays
            // reach a corner before the leader turns it.
            let lag = (0..m)
                .map(|row| cost[row * m + assignment[row]])
                .fold(0.0, f64::max);
            let q = if lag > LAG_M { at(self.leader) } else { q };
            out[2 * self.leader] = q.x;
            out[2 * self.leader + 1] = q.y;
            for (row, &i) in relays.iter().enumerate() {
                let col = assignment[row];
                let p = self.towards(col, k, at(i), slots[relays[col]]);
                let cand = in_disk(rng, p, FOLLOW_NOISE_M);
                let p = if self.map.grid.is_free_at(cand) {
                    cand
                } else {
                    p
                };
                out[2 * i] = p.x;
                out[2 * i + 1] = p.y;
            }
            self.separate(out);
            return Some(node);
        }
        // Half the jumps aim at the guide itself, half near it, so a guide that is
        // blocked from the frontier node still gets varied attempts.
        let spread = if rng.random::<f64>() < 0.5 {
            0.0
        } else {
            0.5 * self.spread_m * rng.random::<f64>()
        };
        scatter(&self.map.grid, rng, &slots, spread, out);
        Some(node)
    }
}

/// Writes `slots` to `out`, each displaced uniformly in a disk of radius `spread` when a
/// free cell of `grid` is found within 8 draws.
fn scatter(grid: &OccupancyGrid, rng: &mut StdRng, slots: &[Point], spread: f64, out: &mut [f64]) {
    for (p, &c) in out.chunks_exact_mut(2).zip(slots) {
        let mut q = c;
        if spread > 0.0 {
            for _ in 0..8 {
                let cand = in_disk(rng, c, spread);
                if grid.is_free_at(cand) {
                    q = cand;
                    break;
                }
            }
        }
        p[0] = q.x;
        p[1] = q.y;
    }
}

impl<S: StateSampler, G: GeometryChecker, N: NetworkOracle> ChainSampler<'_, S, G, N> {
    /// The relays of configuration `x`, the guide relay slot of each (by the Hungarian
    /// method on the distance, plus [`WALL_COST_M`] per wall in between), and the cost
    /// matrix (row: relay of `x`, column: relay slot of `slots`).
    fn assign(&self, x: &[f64], slots: &[Point]) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let at = |i: usize| Point::new(x[2 * i], x[2 * i + 1]);
        let relays: Vec<usize> = (0..slots.len()).filter(|&i| i != self.leader).collect();
        let m = relays.len();
        let mut cost = vec![0.0; m * m];
        for (row, &i) in relays.iter().enumerate() {
            for (col, &j) in relays.iter().enumerate() {
                let walls = self
                    .walls
                    .map_or(0, |map| map.obstacles_between(at(i), slots[j]));
                cost[row * m + col] = (slots[j] - at(i)).norm() + WALL_COST_M * walls as f64;
            }
        }
        let assignment = if m > 0 {
            assignment::hungarian(&cost, m)
        } else {
            Vec::new()
        };
        (relays, assignment, cost)
    }

    /// Pushes relays of `x` apart (the leader stays) until every pair is 2·radius + 0.1 m
    /// apart, a few passes at most, keeping each robot in free cells: the targets of a
    /// following push then do not ask two relays into one doorway.
    fn separate(&self, x: &mut [f64]) {
        let sep = self.min_spacing_m - PACK_GAP_M + 0.1;
        let n = x.len() / 2;
        for _ in 0..3 {
            let mut moved = false;
            for i in 0..n {
                for j in i + 1..n {
                    let (pi, pj) = (
                        Point::new(x[2 * i], x[2 * i + 1]),
                        Point::new(x[2 * j], x[2 * j + 1]),
                    );
                    let d = pj - pi;
                    let l = d.norm();
                    if l >= sep {
                        continue;
                    }
                    let u = if l > 1e-9 {
                        d / l
                    } else {
                        nalgebra::Vector2::new(1.0, 0.0)
                    };
                    let deficit = sep - l;
                    // The leader holds; otherwise both give way.
                    let (si, sj) = match (i == self.leader, j == self.leader) {
                        (true, _) => (0.0, deficit),
                        (_, true) => (deficit, 0.0),
                        _ => (0.5 * deficit, 0.5 * deficit),
                    };
                    let (qi, qj) = (pi - u * si, pj + u * sj);
                    if self.map.grid.is_free_at(qi) && self.map.grid.is_free_at(qj) {
                        x[2 * i] = qi.x;
                        x[2 * i + 1] = qi.y;
                        x[2 * j] = qj.x;
                        x[2 * j + 1] = qj.y;
                        moved = true;
                    }
                }
            }
            if !moved {
                break;
            }
        }
    }

    /// A robot at `from`, moved at most [`FOLLOW_M`] towards `slot` (relay slot `i` of stop
    /// `k` of the active route): straight when no wall is in between, else along a grid
    /// route to the slot (cached per slot while the robot stays near it).
    fn towards(&mut self, i: usize, k: usize, from: Point, slot: Point) -> Point {
        let straight = |from: Point| {
            let d = slot - from;
            let l = d.norm();
            from + if l > FOLLOW_M { d * (FOLLOW_M / l) } else { d }
        };
        let Some(map) = self.walls else {
            return straight(from);
        };
        if map.obstacles_between(from, slot) == 0 {
            return straight(from);
        }
        let key = (i, self.active, k);
        let cached = self
            .detours
            .get(&key)
            .is_some_and(|path| project(path, from, (0.0, f64::INFINITY)).1 <= FOLLOW_M);
        if !cached {
            let path = grid::grid_route(&self.map.grid, from, slot, self.snap)
                .unwrap_or_else(|| vec![from, slot]);
            self.detours.insert(key, path);
        }
        let path = &self.detours[&key];
        let (s, _) = project(path, from, (0.0, f64::INFINITY));
        polyline::point_at(path, s + FOLLOW_M)
    }

    /// The transfer guide at fraction `t` of the motion: every robot at fraction `t` of
    /// its own shortest path from its start to its slot of C(x_ℓ,g) (the leader on π).
    fn transfer_at(&mut self, t: f64, rng: &mut StdRng) -> Vec<Point> {
        if self.transfer.is_none() {
            let active = std::mem::replace(&mut self.active, 0);
            let last = self.routes[0].stops.len() - 1;
            let goal_slots = self.stop(last, rng).to_vec();
            self.active = active;
            let paths = (0..self.start.len())
                .map(|i| {
                    if i == self.leader {
                        self.routes[0].pts.clone()
                    } else {
                        grid::grid_route(&self.map.grid, self.start[i], goal_slots[i], self.snap)
                            .unwrap_or_else(|| vec![self.start[i], goal_slots[i]])
                    }
                })
                .map(|p| {
                    let len = polyline::polyline_length(&p);
                    (p, len)
                })
                .collect();
            self.transfer = Some(paths);
        }
        self.transfer
            .as_ref()
            .expect("just computed")
            .iter()
            .map(|(p, len)| polyline::point_at(p, t * len))
            .collect()
    }
}

/// The computed stop next to stop `k` (the one before it first), if any.
fn neighbour(stops: &[Option<Vec<Point>>], k: usize) -> Option<Vec<Point>> {
    let before = k.checked_sub(1).and_then(|j| stops[j].clone());
    before.or_else(|| stops.get(k + 1).cloned().flatten())
}

/// Arc length of the point of `poly` nearest to `p` among those with arc length in
/// `window`, and the distance to it (∞ when the window misses the polyline).
fn project(poly: &[Point], p: Point, window: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = window;
    let mut best = (0.0, f64::INFINITY);
    let mut acc = 0.0;
    for w in poly.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = b - a;
        let l = ab.norm();
        // The part of this segment inside the window, as a range of t.
        let (t_lo, t_hi) = if l > 0.0 {
            (((lo - acc) / l).max(0.0), ((hi - acc) / l).min(1.0))
        } else {
            (0.0, if acc >= lo && acc <= hi { 0.0 } else { -1.0 })
        };
        if t_lo <= t_hi {
            let t = if l > 0.0 {
                ((p - a).dot(&ab) / (l * l)).clamp(t_lo, t_hi)
            } else {
                0.0
            };
            let d = (p - (a + ab * t)).norm();
            if d < best.1 {
                best = (acc + t * l, d);
            }
        }
        acc += l;
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// An L-shaped corridor 2 m wide: along y ∈ [0, 2] for x ∈ [0, 12], then up x ∈ [10, 12]
    /// to y = 12. Cells of 0.1 m.
    fn l_corridor() -> OccupancyGrid {
        let (w, h) = (120, 120);
        let mut occupied = vec![true; w * h];
        for r in 0..h {
            for c in 0..w {
                let (x, y) = ((c as f64 + 0.5) * 0.1, (r as f64 + 0.5) * 0.1);
                let inside = (y > 0.4 && y < 1.6 && x > 0.4 && x < 11.6)
                    || (x > 10.4 && x < 11.6 && y > 0.4 && y < 11.6);
                occupied[r * w + c] = !inside;
            }
        }
        OccupancyGrid {
            width: w,
            height: h,
            resolution_m: 0.1,
            origin: Point::origin(),
            occupied,
        }
    }

    struct Nothing;
    impl StateSampler for Nothing {
        fn sample(&mut self, _rng: &mut StdRng, out: &mut [f64]) {
            out.fill(-1.0);
        }
    }

    fn sampler(n: usize) -> ChainSampler<'static, Nothing> {
        let base = Point::new(1.0, 1.0);
        let map = Arc::new(ChainMap::new(l_corridor(), base, 6).expect("base is free"));
        // Relays 1..n-1 west, the leader east, all in the lower corridor.
        let start: Vec<Point> = (0..n)
            .map(|i| Point::new(1.8 + 0.6 * i as f64, 1.0))
            .collect();
        ChainSampler::new(
            Nothing,
            map,
            &start,
            n,
            Point::new(11.0, 11.0),
            0.2,
            1.0,
            0.3,
        )
        .expect("a route exists")
    }

    /// A square ring corridor 2 m wide round a 10 × 10 m block: x, y ∈ [0, 14].
    fn ring() -> OccupancyGrid {
        let (w, h) = (140, 140);
        let mut occupied = vec![true; w * h];
        for r in 0..h {
            for c in 0..w {
                let (x, y) = ((c as f64 + 0.5) * 0.1, (r as f64 + 0.5) * 0.1);
                let inner = (0.4..13.6).contains(&x) && (0.4..13.6).contains(&y);
                let block = (1.6..12.4).contains(&x) && (1.6..12.4).contains(&y);
                occupied[r * w + c] = !inner || block;
            }
        }
        OccupancyGrid {
            width: w,
            height: h,
            resolution_m: 0.1,
            origin: Point::origin(),
            occupied,
        }
    }

    #[test]
    fn a_field_that_avoids_a_route_takes_the_other_way_round() {
        let map = ChainMap::new(ring(), Point::new(1.0, 1.0), 6).unwrap();
        // The goal is off the diagonal, so the shortest way is east then north.
        let goal = Point::new(13.0, 10.0);
        let first = map.path_from_base(goal, 6).unwrap();
        assert!(first.iter().all(|p| p.x > 0.9 && p.y < 10.5), "{first:?}");
        let alt = map.avoiding(std::slice::from_ref(&first), 1.5, 3.0);
        let second = alt.path_from_base(goal, 6).unwrap();
        // North along the west side, then east along the top and down to the goal.
        assert!(second.iter().any(|p| p.y > 12.0), "{second:?}");
        assert!(second.iter().all(|p| p.x < 1.6 || p.y > 9.5), "{second:?}");
        for w in second.windows(2) {
            assert!(grid::grid_line_is_free(alt.grid(), w[0], w[1]));
        }
        // Avoiding nothing is the plain field.
        let same = map.avoiding(&[], 1.5, 3.0).path_from_base(goal, 6).unwrap();
        assert_eq!(same, first);
        // The chain on the long way: the leader at the goal, one relay per corner.
        let chain = alt.chain_at(goal, 3, 2, 0.7, 6).unwrap();
        assert_eq!(chain[2], goal);
        assert!(chain[..2].iter().all(|p| p.y > 12.0), "{chain:?}");
    }

    #[test]
    fn the_distance_field_path_turns_the_corner_inside_the_free_space() {
        let map = ChainMap::new(l_corridor(), Point::new(1.0, 1.0), 6).unwrap();
        let gamma = map.path_from_base(Point::new(11.0, 11.0), 6).unwrap();
        assert_eq!(gamma[0], Point::new(1.0, 1.0));
        assert_eq!(*gamma.last().unwrap(), Point::new(11.0, 11.0));
        // One corner: about 10 m east then 10 m north.
        let len = polyline::polyline_length(&gamma);
        assert!((18.5..20.5).contains(&len), "γ length {len}");
        for w in gamma.windows(2) {
            assert!(grid::grid_line_is_free(map.grid(), w[0], w[1]));
        }
    }

    #[test]
    fn chain_slots_split_the_path_into_equal_links_with_ranks_by_position() {
        let mut s = sampler(4);
        // Ranks follow the start order along the corridor: the westmost relay is rank 1.
        assert_eq!(s.rank, vec![1, 2, 3, 0]);
        let last = s.routes[0].stops.len() - 1;
        let mut rng = StdRng::seed_from_u64(1);
        let c = s.stop(last, &mut rng).to_vec();
        assert!((c[3] - Point::new(11.0, 11.0)).norm() < 1e-9);
        // One relay at γ's corner, the other two splitting the arms: four hops of nearly
        // equal length, each in line of sight on the chain's grid.
        let gamma = s.map.path_from_base(Point::new(11.0, 11.0), 6).unwrap();
        // String pulling on cells may split the corner into two close vertices.
        assert!((3..=4).contains(&gamma.len()), "one corner: {gamma:?}");
        assert!(c.iter().any(|p| (p - gamma[1]).norm() < 1e-9));
        let len = polyline::polyline_length(&gamma);
        let mut prev = Point::new(1.0, 1.0);
        for (i, &p) in c.iter().enumerate() {
            let d = (p - prev).norm();
            assert!(
                (0.85 * len / 4.0..1.15 * len / 4.0).contains(&d),
                "hop {i}: {d}"
            );
            assert!(
                grid::grid_line_is_free(s.map.grid(), prev, p),
                "hop {i} blocked"
            );
            prev = p;
        }
    }

    #[test]
    fn corner_slots_put_a_relay_on_every_corner_and_balance_the_rest() {
        let gamma = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 2.0),
            Point::new(20.0, 2.0),
        ];
        // Two corners, five relays: three go to the long pieces, never to the short one.
        let slots = corner_slots(&gamma, 5, 0.5).unwrap();
        assert_eq!(slots.len(), 5);
        assert!(slots.contains(&gamma[1]) && slots.contains(&gamma[2]));
        let mut prev = gamma[0];
        let mut longest: f64 = 0.0;
        for &p in slots.iter().chain([&gamma[3]]) {
            longest = longest.max((p - prev).norm());
            prev = p;
        }
        assert!((longest - 5.0).abs() < 1e-9, "longest hop {longest}");
        // More corners than relays: no such split.
        assert!(corner_slots(&gamma, 1, 0.5).is_none());
        // Two vertices 0.1 m apart count as one corner.
        let stair = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.1, 0.1),
            Point::new(10.1, 10.0),
        ];
        let slots = corner_slots(&stair, 1, 0.5).unwrap();
        assert_eq!(slots, vec![Point::new(10.0, 0.0)]);
    }

    #[test]
    fn samples_follow_the_frontier_and_stay_free() {
        let mut s = sampler(3);
        let mut rng = StdRng::seed_from_u64(3);
        let mut x = vec![0.0; 6];
        let mut max_leader_x: f64 = 0.0;
        for _ in 0..200 {
            s.sample(&mut rng, &mut x);
            for p in x.chunks_exact(2) {
                assert!(
                    s.map.grid().is_free_at(Point::new(p[0], p[1])),
                    "sample {p:?}"
                );
            }
            max_leader_x = max_leader_x.max(x[4]);
        }
        // Frontier at 0: the leader is sampled within 2 m (+ spread) of its start.
        assert!(
            max_leader_x < 3.0 + 2.0 + 0.3 + 1e-9,
            "leader x {max_leader_x}"
        );
        // Observing nodes 2, 4 and 6 m along π moves the window there; a single jump
        // of 6 m would not (the frontier moves at most 4 m per node).
        s.observe(1, &[2.0, 1.0, 2.6, 1.0, 9.0, 1.0]);
        assert!(s.frontier_m() < 1e-9, "frontier {}", s.frontier_m());
        s.observe(1, &[2.0, 1.0, 2.6, 1.0, 5.0, 1.0]);
        s.observe(2, &[2.0, 1.0, 2.6, 1.0, 7.0, 1.0]);
        s.observe(3, &[2.0, 1.0, 2.6, 1.0, 9.0, 1.0]);
        assert!(
            (s.frontier_m() - 6.0).abs() < 0.2,
            "frontier {}",
            s.frontier_m()
        );
        let mut min_leader_x = f64::INFINITY;
        for _ in 0..200 {
            s.sample(&mut rng, &mut x);
            min_leader_x = min_leader_x.min(x[4]);
        }
        assert!(
            min_leader_x > 9.0 - 1.0 - 0.3 - 1e-9,
            "leader x {min_leader_x}"
        );
        // A leader off the route does not move the frontier.
        s.observe(4, &[2.0, 1.0, 2.6, 1.0, 5.0, 9.0]);
        assert!((s.frontier_m() - 6.0).abs() < 0.2);
    }

    #[test]
    fn projection_keeps_to_its_window_on_a_route_that_comes_back() {
        // Out along y = 0, back along y = 1.
        let route = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 1.0),
            Point::new(0.0, 1.0),
        ];
        let p = Point::new(2.0, 0.9);
        let (s, d) = project(&route, p, (0.0, f64::INFINITY));
        assert!((s - 19.0).abs() < 1e-9 && (d - 0.1).abs() < 1e-9, "{s} {d}");
        let (s, d) = project(&route, p, (0.0, 4.0));
        assert!((s - 2.0).abs() < 1e-9 && (d - 0.9).abs() < 1e-9, "{s} {d}");
        let (_, d) = project(&route, p, (30.0, 40.0));
        assert!(d.is_infinite());
    }

    #[test]
    fn pushes_start_at_a_frontier_node_and_take_short_free_steps() {
        let mut s = sampler(3).with_push(1.0);
        let mut rng = StdRng::seed_from_u64(5);
        let mid = [3.0, 1.0, 4.5, 1.0, 6.0, 1.0];
        let near = [2.0, 1.0, 3.0, 1.0, 5.5, 1.0];
        s.observe(7, &near);
        s.observe(9, &mid);
        let mut x = vec![0.0; 6];
        let mut from_mid = 0;
        for _ in 0..200 {
            let node = s.direct(&mut rng, &mut x).expect("p_push = 1");
            // The root is more than 1 m behind the frontier by now.
            assert!([7, 9].contains(&node), "node {node}");
            for p in x.chunks_exact(2) {
                assert!(
                    s.map.grid().is_free_at(Point::new(p[0], p[1])),
                    "target {p:?}"
                );
            }
            // The leader moves at most 1.5 m along the route (plus its offset from it).
            let origin = if node == 7 { &near } else { &mid };
            let o = Point::new(origin[4], origin[5]);
            let off = s
                .routes
                .iter()
                .map(|r| project(&r.pts, o, (0.0, f64::INFINITY)).1)
                .fold(f64::INFINITY, f64::min);
            let lead = (Point::new(x[4], x[5]) - o).norm();
            assert!(lead <= PUSH_MAX_M + off + 1e-9, "leader step {lead}");
            from_mid += usize::from(node == 9);
        }
        // Every candidate is used.
        assert!(
            from_mid > 20 && from_mid < 180,
            "{from_mid} of 200 from node 9"
        );
    }

    #[test]
    fn without_chain_bias_the_inner_sampler_answers() {
        let mut s = sampler(3);
        s.p_chain = 0.0;
        let mut rng = StdRng::seed_from_u64(1);
        let mut x = vec![0.0; 6];
        s.sample(&mut rng, &mut x);
        assert!(x.iter().all(|&v| v == -1.0));
    }
}
