//! Guide configurations improved on eq. (5)'s a_Δ (beyond the paper).
//!
//! Equal links along γ are a good guess but not the optimum: where every hop is near its
//! limit (far waypoints at high a_min), a chain configuration can have a_Δ < 0 where a
//! nearby one has a_Δ > 0, and the RRT would have to find it by chance. The [`Refiner`]
//! hill-climbs the guides, judging moves by the margin of a fixed α; [`search_goal`]
//! finds the goal tree's root x_g by moves judged by solves of eq. (5).

use nalgebra::DMatrix;
use rand::RngExt;
use rand::rngs::StdRng;

use crate::Point;
use crate::planner::sampling::in_disk;
use crate::planner::validity::{GeometryChecker, NetworkCounters, NetworkOracle};

/// A chain configuration whose best a_Δ is below this is refined ([`Refiner`]); the
/// search for x_g stops once it reaches it.
pub(super) const REFINE_BELOW: f64 = 0.1;
/// A climb re-solves eq. (5) after this many moves.
const RESOLVE_EVERY: usize = 10;
/// A neighbouring stop's configuration with at least this a_Δ is kept as it is.
const STICK_ABOVE: f64 = 0.02;
/// Largest displacement of one refinement move, metres.
const REFINE_STEP_M: f64 = 0.5;
/// Rounds of the hill climb on x_g when the goal search is off.
pub(super) const GOAL_CLIMBS: usize = 10;
/// [`search_goal`]'s first move radius, metres; it shrinks by [`GOAL_STEP_DECAY`] every
/// eighth of the budget down to [`GOAL_STEP_MIN_M`]. Moves of metres let a relay jump to
/// another corner or hop length.
const GOAL_STEP_M: f64 = 6.0;
const GOAL_STEP_DECAY: f64 = 0.7;
const GOAL_STEP_MIN_M: f64 = 0.05;

/// Local search for a goal configuration with the most a_Δ, from the chain configuration
/// `x` at the goal: each move displaces one or two robots (the leader too, within
/// `leader_slack_m` of where it stands in `x`) uniformly in a disk whose radius shrinks
/// from 6 m to 5 cm, and is kept when the state is free and eq. (5)'s a_Δ grows. Stops
/// after `solves` solves or once a_Δ ≥ `enough`. Returns the final a_Δ (−∞ when no free
/// state was found); `alpha` ends as the α solved at `x`.
///
/// Every move is judged by a solve, not by the margin of a fixed α as in the guide
/// stops' climb ([`Refiner`]): at an optimum of eq. (5) the robust margins of the robots
/// are tight together, and the robots a move does not touch keep theirs, so a fixed α's
/// margin cannot rise above a_Δ by moving one robot, and the climb stays where it
/// started. `tests/planner.rs` checks that this search finds a reliable configuration
/// where the chain has none (N = 5 at a_min = 0.51, waypoint 6 of the benchmark).
#[allow(clippy::too_many_arguments)]
pub fn search_goal<G, N>(
    geometry: &mut G,
    network: &mut N,
    alpha: &mut DMatrix<f64>,
    x: &mut [f64],
    leader: usize,
    leader_slack_m: f64,
    solves: usize,
    enough: f64,
    rng: &mut StdRng,
) -> f64
where
    G: GeometryChecker + ?Sized,
    N: NetworkOracle + ?Sized,
{
    let n = x.len() / 2;
    let goal = Point::new(x[2 * leader], x[2 * leader + 1]);
    // A move is kept only when its a_Δ beats the best so far, so its solve is a decision
    // against that (`NetworkOracle::decide`; −∞ solves to the optimum).
    let mut score = |y: &[f64], alpha: &mut DMatrix<f64>, best: f64| {
        let l = Point::new(y[2 * leader], y[2 * leader + 1]);
        if (l - goal).norm() > leader_slack_m || !geometry.state_is_free(y) {
            return f64::NEG_INFINITY;
        }
        network.load(y);
        network.decide(alpha, best)
    };
    let mut best = score(x, alpha, f64::NEG_INFINITY);
    if n == 0 || solves == 0 {
        return best;
    }
    let mut y = x.to_vec();
    let mut trial = alpha.clone();
    let mut step = GOAL_STEP_M;
    let decay_every = (solves / 8).max(1);
    for it in 1..=solves {
        if best >= enough {
            break;
        }
        y.copy_from_slice(x);
        let moved = if n > 1 && rng.random::<f64>() < 0.5 {
            2
        } else {
            1
        };
        for _ in 0..moved {
            let i = rng.random_range(0..n);
            let q = in_disk(rng, Point::new(y[2 * i], y[2 * i + 1]), step);
            y[2 * i] = q.x;
            y[2 * i + 1] = q.y;
        }
        let a = score(&y, &mut trial, best);
        if a > best {
            best = a;
            x.copy_from_slice(&y);
            alpha.copy_from(&trial);
        }
        if it % decay_every == 0 {
            step = (step * GOAL_STEP_DECAY).max(GOAL_STEP_MIN_M);
        }
    }
    best
}

/// Local improvement of a chain configuration on eq. (5)'s a_Δ: random moves of one relay
/// at a time within 0.5 m, kept when the state is free and a_Δ grows (a hill
/// climb). Equal links along γ are a good guess but not the optimum: where every hop is
/// near its limit (far waypoints at high a_min), the guess can have a_Δ < 0 where a
/// nearby configuration has a_Δ > 0, and the RRT would have to find it by chance.
/// Refinement runs only on configurations with a_Δ below 0.1, so it costs nothing
/// on easy subtasks. It works on a fork of the planner's network oracle (the same radio
/// model and moment table, its own workspace and counters) and a copy of its geometry,
/// because the RRT holds the planner's while it samples.
pub struct Refiner<G, N> {
    pub(super) network: N,
    pub(super) geometry: G,
    pub(super) alpha: DMatrix<f64>,
    iterations: usize,
}

impl<G: GeometryChecker, N: NetworkOracle> Refiner<G, N> {
    /// Up to `iterations` moves per configuration.
    pub fn new(network: N, geometry: G, iterations: usize) -> Self {
        let n1 = network.n_nodes();
        Self {
            network,
            geometry,
            alpha: DMatrix::zeros(n1, n1),
            iterations,
        }
    }

    /// The network oracle's counters (its eq. (5) solves and their time).
    pub fn counters(&self) -> NetworkCounters {
        self.network.counters()
    }

    /// Best a_Δ at `x` (−∞ when `x` is not free).
    pub(super) fn score(&mut self, x: &[f64]) -> f64 {
        if !self.geometry.state_is_free(x) {
            return f64::NEG_INFINITY;
        }
        self.network.load(x);
        self.network.solve(&mut self.alpha)
    }

    /// Improves `x` in place; `leader` (0-based) does not move. Returns the final a_Δ.
    ///
    /// `neighbour` is the refined configuration of an adjacent stop with the leader moved
    /// to `x`'s leader. It is preferred for continuity: kept as it is while its a_Δ is at
    /// least [`STICK_ABOVE`], else climbed from first, so consecutive stops differ by the
    /// leader's step and a few short relay moves and EXTEND between them is short. The
    /// fresh configuration `x` is taken only when it ends better than the neighbour's
    /// climb (a new chain, e.g. after a corner of γ(q) appeared).
    pub(super) fn refine(
        &mut self,
        x: &mut [f64],
        neighbour: Option<&[f64]>,
        leader: usize,
        rng: &mut StdRng,
    ) -> f64 {
        let near = neighbour.map(|nb| {
            let mut y = nb.to_vec();
            let mut a = self.score(&y);
            if a < STICK_ABOVE {
                a = self.climb(&mut y, a, leader, rng);
            }
            (y, a)
        });
        if let Some((y, a)) = &near
            && *a >= STICK_ABOVE
        {
            x.copy_from_slice(y);
            return *a;
        }
        let mut best = self.score(x);
        if best < REFINE_BELOW {
            best = self.climb(x, best, leader, rng);
        }
        match near {
            Some((y, a)) if a > best => {
                x.copy_from_slice(&y);
                a
            }
            _ => best,
        }
    }

    /// Hill climb from `x` until a_Δ ≥ [`REFINE_BELOW`] or the moves run out; returns the
    /// final a_Δ (`best` when no move helped).
    ///
    /// A move is judged by the margin of the current α at the moved configuration, a lower
    /// bound of its a_Δ (a_Δ is the best margin over α) that costs one rate fill instead
    /// of a solve of eq. (5); α is re-solved every [`RESOLVE_EVERY`] moves and at the end.
    /// The climb thus alternates between the relays' positions and the routing.
    pub(super) fn climb(
        &mut self,
        x: &mut [f64],
        best: f64,
        leader: usize,
        rng: &mut StdRng,
    ) -> f64 {
        let n = x.len() / 2;
        if n < 2 || self.iterations == 0 {
            return best;
        }
        // α at x (score solves into self.alpha); −∞ while x is not free.
        let mut m = self.score(x);
        let mut y = x.to_vec();
        for it in 1..=self.iterations {
            if m >= REFINE_BELOW {
                break;
            }
            let mut i = rng.random_range(0..n - 1);
            if i >= leader {
                i += 1;
            }
            let c = Point::new(x[2 * i], x[2 * i + 1]);
            let q = in_disk(rng, c, REFINE_STEP_M);
            y[2 * i] = q.x;
            y[2 * i + 1] = q.y;
            let mg = if !self.geometry.state_is_free(&y) {
                f64::NEG_INFINITY
            } else if m == f64::NEG_INFINITY {
                // The first free state: there is no α yet to judge it by.
                self.score(&y)
            } else {
                self.network.load(&y);
                self.network.margin(&self.alpha)
            };
            if mg > m {
                m = mg;
                x.copy_from_slice(&y);
            } else {
                y[2 * i] = c.x;
                y[2 * i + 1] = c.y;
            }
            if it % RESOLVE_EVERY == 0 {
                m = m.max(self.score(x));
            }
        }
        best.max(self.score(x))
    }
}
