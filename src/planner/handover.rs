//! The handover rules of EXTEND: how a new routing α' takes over from α along an edge.
//!
//! **The paper's rule.** Alg. 2 keeps α while `min_i P[a_i(α, x_k) ≥ a_i,min] ≥ ε`
//! (line 5) and otherwise sets α' = argmax (5) at x_k (line 7). The robust margin
//! `m(α, x) = min_i (ā_i(α, x) − a_i,min − κ √ã_i(α, x))` with κ = Φ⁻¹(ε) is that test in
//! closed form (m ≥ 0 ⇔ reliability ≥ ε, see [`NetworkOracle::margin`]).
//!
//! **Beyond the paper.** Everything below goes further than Alg. 2, which checks α' only
//! at x_k:
//! - *Both ends certified.* α' must also hold at x_{k−1}, where EXTEND puts the switch
//!   state that carries it: `m(α', x_{k−1}) ≥ 0` and `m(α', x_k) ≥ 0`. A re-solved α'
//!   that fails at x_{k−1} is a *handover failure* (a link changed abruptly between the
//!   two states, e.g. lost line of sight).
//! - *Recent α first* ([`AlphaCache`], lazy mode only, `[planner] alpha_cache`). Before a solve, the last
//!   [`ALPHA_CACHE`] solved α are tried in order; the first with `m(α, x_k) ≥ 0` is taken
//!   when `m(α, x_{k−1}) ≥ 0` as well. A margin costs microseconds where a solve of (5)
//!   costs about a millisecond, and the tree often walks where a nearby walk solved.
//! - *No solve when infeasibility is proven.* A configuration that a dual certificate of
//!   an earlier infeasible solve already proves infeasible
//!   ([`NetworkOracle::proves_infeasible`]) has a_Δ < 0; the walk stops without a solve.
//!   The solves that remain, single and joint, only decide whether a_Δ ≥ 0
//!   ([`NetworkOracle::decide`]), so a no ends as soon as a dual bound proves it.
//! - *Blends* ([`ExtendSettings::blend_handover`](super::extend::ExtendSettings)). On a
//!   handover failure, `α_θ = θ α + (1 − θ) α'` for θ = t/[`BLEND_STEPS`],
//!   t = 1..BLEND_STEPS−1. ā is linear in α and √ã a norm of α, so `m(α_θ, x)` is concave
//!   in θ, and so is `min(m(α_θ, x_{k−1}), m(α_θ, x_k))`; the grid point with the largest
//!   such value ≥ 0 becomes α'.
//! - *Joint solve* ([`ExtendSettings::joint_handover`](super::extend::ExtendSettings)).
//!   When no blend holds, (5) is solved at both states at once
//!   ([`NetworkOracle::decide_pair`]: the cones of x_{k−1} and x_k over one α and one
//!   a_Δ), which searches all α where the blends search the line between α and α'.

use nalgebra::DMatrix;

use super::settings::RoutingUpdate;
use super::validity::NetworkOracle;

/// How many recently solved α are tried before a solve of eq. (5).
pub const ALPHA_CACHE: usize = 4;

/// Blend weights θ = t / BLEND_STEPS (t = 1..BLEND_STEPS − 1) tried on a handover
/// failure.
pub const BLEND_STEPS: usize = 16;

/// The α solved most recently (a ring of [`ALPHA_CACHE`]), tried before a solve. A caller
/// that interleaves independent searches on one EXTEND workspace keeps one per search
/// ([`Extender::swap_alpha_cache`](super::extend::Extender::swap_alpha_cache)), so
/// that each search runs as it would alone.
#[derive(Clone, Debug, Default)]
pub struct AlphaCache {
    alphas: Vec<DMatrix<f64>>,
    next: usize,
}

impl AlphaCache {
    /// The first cached α with `m(α, x_k) ≥ 0` (the oracle is loaded at x_k on entry),
    /// when it also has `m(α, x_{k−1}) ≥ 0`. On a miss the oracle is loaded at x_k again.
    fn find<N>(&self, network: &mut N, prev: &[f64], next: &[f64]) -> Option<&DMatrix<f64>>
    where
        N: NetworkOracle + ?Sized,
    {
        let hit = self
            .alphas
            .iter()
            .find(|a| network.margin(a) >= 0.0)
            .filter(|a| {
                network.load(prev);
                network.margin(a) >= 0.0
            });
        if hit.is_none() {
            network.load(next);
        }
        hit
    }

    /// Keeps `alpha`, replacing the oldest once the ring is full.
    fn remember(&mut self, alpha: &DMatrix<f64>) {
        if self.alphas.len() < ALPHA_CACHE {
            self.alphas.push(alpha.clone());
        } else {
            self.alphas[self.next].copy_from(alpha);
        }
        self.next = (self.next + 1) % ALPHA_CACHE;
    }
}

/// How one switch of α at x_{k−1} went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// A cached α holds at both states; no solve.
    Cached,
    /// The α' solved at x_k holds at x_{k−1} too.
    Solved,
    /// α' failed at x_{k−1} (a handover failure); a blend holds at both states.
    Blended,
    /// A handover failure that no blend saved; the joint solve holds at both states.
    Paired,
    /// No α' at x_k: proven infeasible or a_Δ < 0.
    Infeasible,
    /// A handover failure that nothing saved.
    Failed,
}

impl Switch {
    /// True when the switch left an α' that holds at x_{k−1} and x_k.
    pub fn holds(self) -> bool {
        matches!(
            self,
            Switch::Cached | Switch::Solved | Switch::Blended | Switch::Paired
        )
    }

    /// True when the α' solved at x_k failed at x_{k−1}, whether or not it was saved.
    pub fn was_handover_failure(self) -> bool {
        matches!(self, Switch::Blended | Switch::Paired | Switch::Failed)
    }
}

/// The handover rules' settings and reusable scratch.
#[derive(Clone, Debug)]
pub struct Handover {
    blend: bool,
    joint: bool,
    use_cache: bool,
    cache: AlphaCache,
    /// Scratch: the blend under test, and each blend's margin at x_{k−1}.
    mix: DMatrix<f64>,
    blend_margins: Vec<f64>,
}

impl Handover {
    /// Rules with blends, the joint solve and the α cache on or off.
    pub fn new(blend: bool, joint: bool, use_cache: bool) -> Self {
        Self {
            blend,
            joint,
            use_cache,
            cache: AlphaCache::default(),
            mix: DMatrix::zeros(0, 0),
            blend_margins: vec![0.0; BLEND_STEPS],
        }
    }

    /// The α cache.
    pub fn cache_mut(&mut self) -> &mut AlphaCache {
        &mut self.cache
    }

    /// Finds an α' that holds at `prev` (x_{k−1}) and `next` (x_k), where `old` (α)
    /// failed at x_k, and writes it into `new`. The oracle is loaded at x_k on entry.
    /// `update` is the routing mode: the cache, when on, serves only lazy walks.
    pub fn switch<N>(
        &mut self,
        network: &mut N,
        update: RoutingUpdate,
        prev: &[f64],
        next: &[f64],
        old: &DMatrix<f64>,
        new: &mut DMatrix<f64>,
    ) -> Switch
    where
        N: NetworkOracle + ?Sized,
    {
        let cached = self.use_cache && update == RoutingUpdate::Lazy;
        if cached && let Some(hit) = self.cache.find(network, prev, next) {
            new.copy_from(hit);
            return Switch::Cached;
        }
        if network.proves_infeasible() {
            return Switch::Infeasible;
        }
        let feasible = network.decide(new, 0.0) >= 0.0;
        if !feasible {
            return Switch::Infeasible;
        }
        if cached {
            self.cache.remember(new);
        }
        network.load(prev);
        if network.margin(new) >= 0.0 {
            Switch::Solved
        } else if self.blend && self.blend(network, next, old, new) {
            Switch::Blended
        } else if self.joint && network.decide_pair(prev, next, new, 0.0) >= 0.0 {
            Switch::Paired
        } else {
            Switch::Failed
        }
    }

    /// Looks for the blend `θ α + (1 − θ) α'` (α = `old`, α' = `new`) on the θ grid with
    /// the largest `min(m(α_θ, x_{k−1}), m(α_θ, x_k)) ≥ 0` and writes it into `new`. The
    /// oracle is loaded at x_{k−1} on entry and at x_k (`next`) on return.
    fn blend<N>(
        &mut self,
        network: &mut N,
        next: &[f64],
        old: &DMatrix<f64>,
        new: &mut DMatrix<f64>,
    ) -> bool
    where
        N: NetworkOracle + ?Sized,
    {
        if self.mix.shape() != old.shape() {
            self.mix = old.clone();
        }
        let theta = |t: usize| t as f64 / BLEND_STEPS as f64;
        for t in 1..BLEND_STEPS {
            mix_into(&mut self.mix, old, new, theta(t));
            self.blend_margins[t] = network.margin(&self.mix);
        }
        network.load(next);
        let mut best: Option<(usize, f64)> = None;
        for t in 1..BLEND_STEPS {
            let at_prev = self.blend_margins[t];
            if at_prev < 0.0 {
                continue;
            }
            mix_into(&mut self.mix, old, new, theta(t));
            let m = at_prev.min(network.margin(&self.mix));
            if m >= 0.0 && best.is_none_or(|(_, b)| m > b) {
                best = Some((t, m));
            }
        }
        let Some((t, _)) = best else {
            return false;
        };
        mix_into(&mut self.mix, old, new, theta(t));
        new.copy_from(&self.mix);
        true
    }
}

/// `out = θ a + (1 − θ) b`.
fn mix_into(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>, theta: f64) {
    for ((o, x), y) in out.iter_mut().zip(a.iter()).zip(b.iter()) {
        *o = theta * x + (1.0 - theta) * y;
    }
}
