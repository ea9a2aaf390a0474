//! RANDOMSTATE: the state samplers of Sec. III-B, and the factory that builds the one a
//! subtask's attempt uses.
//!
//! - [`uniform`]: every robot uniform over the free cells the team can reach, i.e. over
//!   (Y_free)^N (eq. 8) up to the grid's resolution.
//! - [`goal_bias`], eq. (7): with probability p_g a state of X_g (the leader uniform in
//!   the δ-ball of its goal, the others uniform), otherwise a uniform state outside X_g.
//! - [`predicted`], Alg. 3: with probability p_g a state of X̃_g = Π_i X̃_i,g (each robot
//!   uniform in its enlarged segment of γ, the leader in its δ-ball), otherwise a uniform
//!   state outside X̃_g.
//! - [`chain`] (beyond the paper): samples and directed pushes along the predicted
//!   motion of the relay chain, on top of Alg. 3's sampler.
//!
//! Every sampler is a [`StateSampler`]; the RRT asks each the same questions (a sample,
//! a directed step, a goal configuration, the oracle work it did), so the search never
//! needs to know which one it holds.

pub mod chain;
pub mod goal_bias;
pub mod predicted;
pub mod uniform;

use rand::RngExt;
use rand::rngs::StdRng;

use super::validity::NetworkCounters;
use crate::Point;

pub use goal_bias::GoalBiasedSampler;
pub use predicted::{GoalRegion, PredictedGoal, PredictedGoalSampler, predicted_goal};
pub use uniform::{FreeCells, UniformSampler};

/// Bounded rejection attempts before accepting a sample as is.
pub(crate) const MAX_REJECTIONS: usize = 64;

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

    /// The work a sampler did on its own network oracle (solves of eq. (5) and rate
    /// fills, while refining guides or searching for x_g) and the wall time it spent on
    /// it, seconds: planning work that the RRT's own counters do not see. Default: none.
    fn oracle_work(&self) -> (NetworkCounters, f64) {
        (NetworkCounters::default(), 0.0)
    }
}

/// A uniform point in the disk of radius `r` around `c`.
pub(crate) fn in_disk(rng: &mut StdRng, c: Point, r: f64) -> Point {
    let rho = r * rng.random::<f64>().sqrt();
    let th = std::f64::consts::TAU * rng.random::<f64>();
    Point::new(c.x + rho * th.cos(), c.y + rho * th.sin())
}
