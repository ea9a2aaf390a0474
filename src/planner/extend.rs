//! EXTEND (Alg. 2) with lazy robust routing.
//!
//! EXTEND(x_from, x_to) walks the straight joint-space segment from `x_from` towards `x_to`
//! in steps of the resolution Δx and stops at the last valid state. α is kept while its
//! closed-form reliability stays ≥ ε (robust margin ≥ 0, see [`NetworkOracle`]); eq. (5)
//! is re-solved only when it drops (line 5), or at every step in
//! [`RoutingUpdate::Always`] mode.
//!
//! **Metric and resolution.** Steps are measured in the per-robot maximum norm
//! `d∞(x, y) = max_i ‖x_i − y_i‖₂`: a segment is cut into `⌈d∞(x_from, x_to) / Δx⌉` equal
//! steps, so no robot moves more than Δx (default 0.1 m) between two network checks, for
//! any team size. (The Euclidean joint norm would make the per-robot step shrink like
//! 1/√N for no gain.) Obstacles and separation are checked on the whole step, not only at
//! its ends (capsules, exact closest approach), so Δx only bounds the network sampling.
//! Nearest-neighbour queries and path lengths use the Euclidean norm of R^{2N}.
//!
//! **Routing along an edge.** When α fails at `x_k`, a new α' takes over at `x_{k−1}`,
//! which becomes a *switch state* carrying α', so every segment of the output is verified
//! at all its Δx points, both ends included, under the α of its first state. How α' is
//! found (recent α first, the re-solve of eq. (5), and blends or a joint solve when α'
//! does not hold at `x_{k−1}`) is the [`handover`](super::handover) module's part; when
//! no α' holds at both states, EXTEND stops at `x_{k−1}`.
//!
//! **Obstacles.** A step that collides ends the walk, as in Alg. 2, unless
//! [`ExtendSettings::freeze_blocked`] is set: then the robots whose own swept disk hits an
//! obstacle stop where they are (a kink state marks the turn) and the others walk on.
//! [`ExtendSettings::halt_on_blocked`] names one robot, the leader, whose block ends the
//! walk all the same: relays that walk on while the leader is pinned against a wall add
//! tree nodes that differ from their parent only in the relays, at the place that every
//! later sample towards the goal picks again.
//!
//! **Extend versus connect.** Alg. 2 walks until `x_to` or an invalid state (RRT-Connect's
//! "connect"); that is the default because verified states are expensive to find and a
//! long valid walk is worth keeping. `max_extend_m` bounds one call (classic "extend") by
//! the Euclidean joint distance, for ablations.

use nalgebra::DMatrix;

pub use super::handover::AlphaCache;
use super::handover::{Handover, Switch};
use super::settings::RoutingUpdate;
use super::validity::{GeometryChecker, NetworkOracle};

/// How one EXTEND ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExtendStatus {
    /// It reached `x_to` (or the step bound) with every state valid.
    Reached,
    /// The leader entered the goal region; the walk stopped there.
    GoalReached,
    /// An invalid state stopped it after at least one valid step.
    Advanced,
    /// Not even the first step was valid; nothing was output.
    Trapped,
}

/// Settings of EXTEND.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtendSettings {
    /// Δx: the largest per-robot displacement between network checks, metres.
    pub resolution_m: f64,
    /// Bound on the Euclidean joint-space length of one call; `None` walks to `x_to`.
    pub max_extend_m: Option<f64>,
    /// When α is recomputed.
    pub update: RoutingUpdate,
    /// When a robot's swept disk hits an obstacle, stop that robot and walk on with the
    /// others (a kink state marks the change of direction) instead of ending the walk.
    pub freeze_blocked: bool,
    /// With `freeze_blocked`: a robot (the leader) whose block ends the walk instead of
    /// freezing it, so that the others do not walk on without it.
    pub halt_on_blocked: Option<usize>,
    /// On a handover failure, look for a blend `θ α + (1 − θ) α'` of the old and the new
    /// α that certifies both x_{k−1} and x_k before stopping the walk.
    pub blend_handover: bool,
    /// On a handover failure that no blend saves, solve eq. (5) jointly at x_{k−1} and
    /// x_k ([`NetworkOracle::solve_pair`]) for one α that certifies both.
    pub joint_handover: bool,
    /// In lazy mode, try the recently solved α ([`AlphaCache`]) before a solve of eq. (5).
    pub alpha_cache: bool,
}

/// Counters of EXTEND.
#[derive(Clone, Copy, Debug, Default)]
pub struct ExtendCounters {
    /// EXTEND calls.
    pub calls: u64,
    /// Δx steps attempted.
    pub steps: u64,
    /// α switches kept (switch states output).
    pub switches: u64,
    /// Re-solved α that did not also hold at the previous state.
    pub handover_failures: u64,
    /// Of those, the ones a blend of the old and the new α saved (the walk went on).
    pub handover_blends: u64,
    /// Of those, the ones a joint solve at both states saved.
    pub handover_pairs: u64,
    /// Times robots were frozen against an obstacle.
    pub freezes: u64,
    /// α switches served by a recently solved α instead of a new solve of eq. (5).
    pub cache_hits: u64,
}

/// The states one EXTEND produced, in order: zero or more switch states, then the final
/// state. State k's α is used from state k to state k+1; the first segment (from
/// `x_from`) uses `x_from`'s α. Buffers are reused across calls.
#[derive(Clone, Debug)]
pub struct ExtendPath {
    dim: usize,
    xs: Vec<f64>,
    /// Per state: index into `pool`, or `FROM` for x_from's α.
    slots: Vec<usize>,
    pool: Vec<DMatrix<f64>>,
    used: usize,
}

const FROM: usize = usize::MAX;

impl ExtendPath {
    /// Empty path for configurations of dimension `dim` and α of size `n_nodes`².
    pub fn new(dim: usize, n_nodes: usize) -> Self {
        Self {
            dim,
            xs: Vec::new(),
            slots: Vec::new(),
            pool: vec![DMatrix::zeros(n_nodes, n_nodes)],
            used: 0,
        }
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True when EXTEND output nothing.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Configuration of state `k`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.xs[k * self.dim..(k + 1) * self.dim]
    }

    /// α of state `k`: `None` when it is x_from's α (no switch yet).
    pub fn alpha(&self, k: usize) -> Option<&DMatrix<f64>> {
        let slot = self.slots[k];
        (slot != FROM).then(|| &self.pool[slot])
    }

    /// Pool slot of state `k`'s α (`None` for x_from's α): consecutive states with the
    /// same slot share one α.
    pub fn alpha_slot(&self, k: usize) -> Option<usize> {
        let slot = self.slots[k];
        (slot != FROM).then_some(slot)
    }

    /// The final state.
    pub fn last(&self) -> Option<&[f64]> {
        (!self.is_empty()).then(|| self.state(self.len() - 1))
    }

    fn clear(&mut self) {
        self.xs.clear();
        self.slots.clear();
        self.used = 0;
    }

    /// The α of pool slot `slot`, `from_alpha` for `FROM`.
    fn alpha_in<'a>(&'a self, slot: usize, from_alpha: &'a DMatrix<f64>) -> &'a DMatrix<f64> {
        if slot == FROM {
            from_alpha
        } else {
            &self.pool[slot]
        }
    }

    /// The α in use (slot `slot`, `from_alpha` for `FROM`) and the scratch α of the next
    /// switch (allocated once per pool slot).
    fn in_use_and_candidate<'a>(
        &'a mut self,
        slot: usize,
        from_alpha: &'a DMatrix<f64>,
    ) -> (&'a DMatrix<f64>, &'a mut DMatrix<f64>) {
        if self.used == self.pool.len() {
            let n = self.pool[0].nrows();
            self.pool.push(DMatrix::zeros(n, n));
        }
        let (done, rest) = self.pool.split_at_mut(self.used);
        let in_use = if slot == FROM {
            from_alpha
        } else {
            &done[slot]
        };
        (in_use, &mut rest[0])
    }

    /// Makes the candidate α the one in use from state `x` on and returns its slot.
    fn commit_candidate(&mut self, x: &[f64]) -> usize {
        let slot = self.used;
        self.used += 1;
        self.push(x, slot);
        slot
    }

    fn push(&mut self, x: &[f64], slot: usize) {
        self.xs.extend_from_slice(x);
        self.slots.push(slot);
    }
}

/// The reusable EXTEND workspace.
#[derive(Clone, Debug)]
pub struct Extender {
    settings: ExtendSettings,
    /// The current segment: from `origin` to `target`, with x_{k−1} = `prev` and
    /// x_k = `next`.
    target: Vec<f64>,
    origin: Vec<f64>,
    prev: Vec<f64>,
    next: Vec<f64>,
    blocked: Vec<usize>,
    handover: Handover,
    /// Counters since construction.
    pub counters: ExtendCounters,
}

/// Per-robot maximum displacement `d∞(a, b)`.
pub fn max_robot_distance(a: &[f64], b: &[f64]) -> f64 {
    a.chunks_exact(2)
        .zip(b.chunks_exact(2))
        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
        .fold(0.0, f64::max)
}

/// Euclidean joint-space distance.
pub fn joint_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f64>()
        .sqrt()
}

impl ExtendCounters {
    /// Counts one switch of α.
    fn count(&mut self, switch: Switch) {
        if switch.holds() {
            self.switches += 1;
        }
        if switch.was_handover_failure() {
            self.handover_failures += 1;
        }
        match switch {
            Switch::Cached => self.cache_hits += 1,
            Switch::Blended => self.handover_blends += 1,
            Switch::Paired => self.handover_pairs += 1,
            Switch::Solved | Switch::Infeasible | Switch::Failed => {}
        }
    }
}

impl Extender {
    /// A workspace for configurations of dimension `dim`.
    pub fn new(dim: usize, settings: ExtendSettings) -> Self {
        Self {
            settings,
            target: vec![0.0; dim],
            origin: vec![0.0; dim],
            blocked: Vec::with_capacity(dim / 2),
            prev: vec![0.0; dim],
            next: vec![0.0; dim],
            handover: Handover::new(
                settings.blend_handover,
                settings.joint_handover,
                settings.alpha_cache,
            ),
            counters: ExtendCounters::default(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &ExtendSettings {
        &self.settings
    }

    /// Exchanges the α cache with `other`.
    pub fn swap_alpha_cache(&mut self, other: &mut AlphaCache) {
        std::mem::swap(self.handover.cache_mut(), other);
    }

    /// Alg. 2 from `from` (whose α `from_alpha` is valid there) towards `to`. `goal` tells
    /// when the leader has arrived; the walk stops at the first such state. Writes the
    /// states into `out` (see [`ExtendPath`]).
    #[allow(clippy::too_many_arguments)]
    pub fn extend<G, N, F>(
        &mut self,
        geometry: &mut G,
        network: &mut N,
        from: &[f64],
        from_alpha: &DMatrix<f64>,
        to: &[f64],
        goal: F,
        out: &mut ExtendPath,
    ) -> ExtendStatus
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        F: Fn(&[f64]) -> bool,
    {
        self.counters.calls += 1;
        out.clear();
        self.aim(from, to);
        let mut alpha = FROM; // the pool slot of the α in use
        let mut advanced = false;
        let mut froze = false;
        // One straight segment per pass; freezing robots starts a new one.
        let status = 'segment: loop {
            let n_steps = self.n_steps();
            for k in 1..=n_steps {
                self.steer(k, n_steps);
                if !geometry.motion_is_free(&self.prev, &self.next) {
                    if self.freeze_blocked(geometry, out, alpha) {
                        froze = true;
                        continue 'segment;
                    }
                    break 'segment ExtendStatus::Advanced;
                }
                network.load(&self.next);
                if !self.alpha_holds(network, out.alpha_in(alpha, from_alpha)) {
                    match self.switch_alpha(network, out, alpha, from_alpha) {
                        Some(slot) => alpha = slot,
                        None => break 'segment ExtendStatus::Advanced,
                    }
                }
                std::mem::swap(&mut self.prev, &mut self.next);
                advanced = true;
                if goal(&self.prev) {
                    break 'segment ExtendStatus::GoalReached;
                }
            }
            break ExtendStatus::Reached;
        };
        if !advanced {
            out.clear();
            return ExtendStatus::Trapped;
        }
        self.end_at_last_valid_state(out, alpha);
        if froze && status == ExtendStatus::Reached {
            // The walk ended where the frozen robots stopped, not at `to`.
            return ExtendStatus::Advanced;
        }
        status
    }

    /// Starts a walk: x_{k−1} at `from`, one segment towards `to`, cut to
    /// `max_extend_m` of joint-space length when that is set.
    fn aim(&mut self, from: &[f64], to: &[f64]) {
        self.target.copy_from_slice(to);
        if let Some(bound) = self.settings.max_extend_m {
            let d = joint_distance(from, to);
            if d > bound {
                let s = bound / d;
                for ((t, f), x) in self.target.iter_mut().zip(from).zip(to) {
                    *t = f + s * (x - f);
                }
            }
        }
        self.prev.copy_from_slice(from);
        self.origin.copy_from_slice(from);
    }

    /// Δx steps of the current segment: no robot moves more than Δx in one.
    fn n_steps(&self) -> usize {
        let span = max_robot_distance(&self.origin, &self.target);
        (span / self.settings.resolution_m).ceil() as usize
    }

    /// Steer: x_k, step `k` of `n_steps` on the segment, into `next`. Interpolated from
    /// the segment's origin (not by accumulation) so that steps do not drift.
    fn steer(&mut self, k: usize, n_steps: usize) {
        self.counters.steps += 1;
        if k == n_steps {
            self.next.copy_from_slice(&self.target);
            return;
        }
        let s = k as f64 / n_steps as f64;
        for ((y, f), t) in self.next.iter_mut().zip(&self.origin).zip(&self.target) {
            *y = f + s * (t - f);
        }
    }

    /// Line 5 of Alg. 2: whether `alpha` keeps `m(α, x_k) ≥ 0` at the loaded x_k. Never
    /// in [`RoutingUpdate::Always`] mode, which re-solves at every step.
    fn alpha_holds<N>(&self, network: &mut N, alpha: &DMatrix<f64>) -> bool
    where
        N: NetworkOracle + ?Sized,
    {
        match self.settings.update {
            RoutingUpdate::Lazy => network.margin(alpha) >= 0.0,
            RoutingUpdate::Always => false,
        }
    }

    /// Line 7 of Alg. 2 with the handover rules: an α' that holds at x_{k−1} and x_k
    /// takes over from the α in slot `alpha` at x_{k−1} (a switch state). Returns its
    /// slot, or `None` when there is none and the walk ends at x_{k−1}.
    fn switch_alpha<N>(
        &mut self,
        network: &mut N,
        out: &mut ExtendPath,
        alpha: usize,
        from_alpha: &DMatrix<f64>,
    ) -> Option<usize>
    where
        N: NetworkOracle + ?Sized,
    {
        let (old, new) = out.in_use_and_candidate(alpha, from_alpha);
        let update = self.settings.update;
        let switch = self
            .handover
            .switch(network, update, &self.prev, &self.next, old, new);
        self.counters.count(switch);
        switch.holds().then(|| out.commit_candidate(&self.prev))
    }

    /// With [`ExtendSettings::freeze_blocked`], on a step that collides: stops the robots
    /// whose own swept disk hits an obstacle at x_{k−1} and starts a new segment there
    /// (a kink state marks the turn when x_{k−1} is not the segment's origin). False when
    /// the walk ends instead: freezing is off, no single robot is blocked, or the leader
    /// named by [`ExtendSettings::halt_on_blocked`] is.
    fn freeze_blocked<G>(&mut self, geometry: &mut G, out: &mut ExtendPath, alpha: usize) -> bool
    where
        G: GeometryChecker + ?Sized,
    {
        if !self.settings.freeze_blocked {
            return false;
        }
        self.blocked.clear();
        geometry.blocked_robots(&self.prev, &self.next, &mut self.blocked);
        let halt = self
            .settings
            .halt_on_blocked
            .is_some_and(|l| self.blocked.contains(&l));
        if self.blocked.is_empty() || halt {
            return false;
        }
        for &i in &self.blocked {
            self.target[2 * i] = self.prev[2 * i];
            self.target[2 * i + 1] = self.prev[2 * i + 1];
        }
        self.counters.freezes += 1;
        if self.prev != self.origin {
            out.push(&self.prev, alpha);
        }
        self.origin.copy_from_slice(&self.prev);
        true
    }

    /// Lines 10–13 of Alg. 2: the walk's last valid state x_{k−1} ends the output, unless
    /// it is already there with the α in use (slot `alpha`).
    fn end_at_last_valid_state(&self, out: &mut ExtendPath, alpha: usize) {
        if out.last() != Some(&self.prev[..])
            || out.alpha_slot(out.len() - 1) != (alpha != FROM).then_some(alpha)
        {
            out.push(&self.prev, alpha);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::planner::validity::robot;

    /// A toy world: a disk obstacle and robots of radius `r` in the box [0, 10]².
    pub struct ToyGeometry {
        pub center: (f64, f64),
        pub obstacle_r: f64,
        pub r: f64,
    }

    impl ToyGeometry {
        fn disk_free(&self, x: f64, y: f64) -> bool {
            let (cx, cy) = self.center;
            let inside = x >= self.r && y >= self.r && x <= 10.0 - self.r && y <= 10.0 - self.r;
            inside && ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > self.obstacle_r + self.r
        }
    }

    impl GeometryChecker for ToyGeometry {
        fn state_is_free(&mut self, x: &[f64]) -> bool {
            (0..x.len() / 2).all(|i| {
                let p = robot(x, i);
                self.disk_free(p.x, p.y)
            })
        }
        fn motion_is_free(&mut self, a: &[f64], b: &[f64]) -> bool {
            // Dense sampling is fine for a toy.
            let mut y = vec![0.0; a.len()];
            (0..=50).all(|k| {
                let s = k as f64 / 50.0;
                for i in 0..a.len() {
                    y[i] = a[i] + s * (b[i] - a[i]);
                }
                self.state_is_free(&y)
            })
        }
        fn blocked_robots(&mut self, a: &[f64], b: &[f64], out: &mut Vec<usize>) {
            for i in 0..a.len() / 2 {
                let (pa, pb) = (robot(a, i), robot(b, i));
                let hit = (0..=50).any(|k| {
                    let s = k as f64 / 50.0;
                    let p = pa + s * (pb - pa);
                    !self.disk_free(p.x, p.y)
                });
                if hit {
                    out.push(i);
                }
            }
        }
    }

    /// A fake network: "rate" of node i is `range − distance(i, i−1)` along a chain from
    /// the base at the origin; α is a scalar tag (the configuration where it was solved,
    /// in α[(0,0)..]), valid while every robot is within `tolerance` of where it was solved
    /// and the chain links are shorter than `range`.
    pub struct FakeNetwork {
        pub range: f64,
        pub tolerance: f64,
        pub x: Vec<f64>,
        pub solves: usize,
        pub checks: usize,
    }

    impl FakeNetwork {
        pub fn new(n: usize, range: f64, tolerance: f64) -> Self {
            Self {
                range,
                tolerance,
                x: vec![0.0; 2 * n],
                solves: 0,
                checks: 0,
            }
        }
        fn chain_slack(&self) -> f64 {
            let n = self.x.len() / 2;
            let mut prev = (0.0, 0.0);
            let mut slack = f64::INFINITY;
            for i in 0..n {
                let p = (self.x[2 * i], self.x[2 * i + 1]);
                let d = ((p.0 - prev.0).powi(2) + (p.1 - prev.1).powi(2)).sqrt();
                slack = slack.min(self.range - d);
                prev = p;
            }
            slack
        }
        /// The margin the fake assigns to α at the loaded state.
        pub fn margin_of(&self, alpha: &DMatrix<f64>) -> f64 {
            let n = self.x.len() / 2;
            let mut drift: f64 = 0.0;
            for i in 0..n {
                let (sx, sy) = (alpha[(1, 2 * i)], alpha[(1, 2 * i + 1)]);
                drift = drift
                    .max(((self.x[2 * i] - sx).powi(2) + (self.x[2 * i + 1] - sy).powi(2)).sqrt());
            }
            (self.tolerance - drift).min(self.chain_slack())
        }
    }

    impl NetworkOracle for FakeNetwork {
        fn load(&mut self, x: &[f64]) {
            self.x.copy_from_slice(x);
        }
        fn margin(&mut self, alpha: &DMatrix<f64>) -> f64 {
            self.checks += 1;
            self.margin_of(alpha)
        }
        fn solve(&mut self, alpha: &mut DMatrix<f64>) -> f64 {
            self.solves += 1;
            alpha.fill(0.0);
            for (i, v) in self.x.iter().enumerate() {
                alpha[(1, i)] = *v;
            }
            self.chain_slack().min(self.tolerance)
        }
        fn n_nodes(&self) -> usize {
            self.x.len().max(2)
        }
        fn moments(&mut self, _alpha: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
            let n1 = self.x.len() / 2 + 1;
            (vec![0.0; n1], vec![0.0; n1])
        }
        fn fork(&self) -> Self {
            Self::new(self.x.len() / 2, self.range, self.tolerance)
        }
    }

    pub fn toy(n: usize) -> (ToyGeometry, FakeNetwork) {
        (
            ToyGeometry {
                center: (5.0, 5.0),
                obstacle_r: 1.0,
                r: 0.2,
            },
            FakeNetwork::new(n, 4.0, 0.5),
        )
    }

    /// EXTEND's settings in the tests: 0.1 m resolution, no extension limit, no handover
    /// rules, the α cache on.
    pub fn settings(update: RoutingUpdate) -> ExtendSettings {
        ExtendSettings {
            resolution_m: 0.1,
            max_extend_m: None,
            update,
            freeze_blocked: false,
            halt_on_blocked: None,
            blend_handover: false,
            joint_handover: false,
            alpha_cache: true,
        }
    }

    fn solved_alpha(net: &mut FakeNetwork, x: &[f64]) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(net.n_nodes(), net.n_nodes());
        net.load(x);
        assert!(net.solve(&mut a) >= 0.0);
        a
    }

    /// Re-checks every output segment at 10× the resolution with the fake's own margin.
    fn verify(
        out: &ExtendPath,
        from: &[f64],
        from_alpha: &DMatrix<f64>,
        geo: &mut ToyGeometry,
        net: &mut FakeNetwork,
    ) {
        let mut prev = from.to_vec();
        let mut alpha = from_alpha.clone();
        for k in 0..out.len() {
            let x = out.state(k);
            assert!(geo.motion_is_free(&prev, x));
            let steps = ((max_robot_distance(&prev, x) / 0.01).ceil() as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let y: Vec<f64> = prev.iter().zip(x).map(|(a, b)| a + t * (b - a)).collect();
                net.load(&y);
                // Between checks the fake's margin is 1-Lipschitz: allow one Δx of slack.
                assert!(
                    net.margin_of(&alpha) >= -0.1 - 1e-9,
                    "segment {k} fails at t = {t}"
                );
            }
            net.load(x);
            assert!(net.margin_of(&alpha) >= 0.0);
            if let Some(a) = out.alpha(k) {
                alpha = a.clone();
                assert!(
                    net.margin_of(&alpha) >= 0.0,
                    "switch state {k} not certified by its α"
                );
            }
            prev = x.to_vec();
        }
    }

    #[test]
    fn extend_reaches_a_free_target_and_re_solves_only_when_needed() {
        let (mut geo, mut net) = toy(2);
        let from = [1.0, 1.0, 2.0, 1.0];
        let to = [1.0, 3.0, 2.0, 3.0];
        let alpha = solved_alpha(&mut net, &from);
        net.solves = 0;
        let mut ext = Extender::new(4, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(4, net.n_nodes());
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Reached);
        assert_eq!(out.last().unwrap(), &to);
        // 2 m of travel, α valid for 0.5 m of drift: a new α about every 0.5 m.
        assert!((3..=5).contains(&net.solves), "solves = {}", net.solves);
        assert_eq!(net.solves, out.len() - 1);
        verify(&out, &from, &alpha, &mut geo, &mut net);

        // Always mode solves at every one of the 20 steps.
        let mut ext = Extender::new(4, settings(RoutingUpdate::Always));
        net.solves = 0;
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Reached);
        assert_eq!(net.solves, 20);
        verify(&out, &from, &alpha, &mut geo, &mut net);
    }

    #[test]
    fn a_second_walk_over_the_same_ground_reuses_recent_alphas() {
        let (mut geo, mut net) = toy(2);
        let from = [1.0, 1.0, 2.0, 1.0];
        let to = [1.0, 3.0, 2.0, 3.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut ext = Extender::new(4, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(4, net.n_nodes());
        net.solves = 0;
        ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        let first = net.solves;
        assert!(first >= 3 && ext.counters.cache_hits == 0);
        net.solves = 0;
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Reached);
        // The ring holds the last 4 α of the first walk; they serve the second walk's
        // switches without new solves, and every switch is still certified.
        assert!(
            net.solves < first,
            "{} solves, first walk {first}",
            net.solves
        );
        assert!(ext.counters.cache_hits > 0);
        verify(&out, &from, &alpha, &mut geo, &mut net);
    }

    #[test]
    fn extend_stops_before_the_obstacle_and_never_outputs_an_invalid_state() {
        let (mut geo, mut net) = toy(1);
        net.range = 100.0;
        let from = [1.0, 5.0];
        let to = [9.0, 5.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(2, net.n_nodes());
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Advanced);
        let last = out.last().unwrap();
        // Obstacle surface at x = 4 − r = 3.8; the last valid 0.1 m step ends before it.
        assert!(
            last[0] <= 3.8 + 1e-9 && last[0] > 3.65,
            "stopped at {}",
            last[0]
        );
        for k in 0..out.len() {
            assert!(geo.state_is_free(out.state(k)));
        }
        verify(&out, &from, &alpha, &mut geo, &mut net);
    }

    #[test]
    fn extend_stops_where_the_network_breaks() {
        let (mut geo, mut net) = toy(1);
        net.range = 3.0; // one robot, base at the origin: valid while |x| ≤ 3
        let from = [1.0, 1.0];
        let to = [1.0, 4.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(2, net.n_nodes());
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Advanced);
        let last = out.last().unwrap();
        let r = (last[0].powi(2) + last[1].powi(2)).sqrt();
        assert!(r <= 3.0 && r > 2.85, "stopped at radius {r}");
        verify(&out, &from, &alpha, &mut geo, &mut net);
    }

    #[test]
    fn extend_from_an_enclosed_state_is_trapped() {
        let (mut geo, mut net) = toy(1);
        let from = [0.25, 0.25];
        let to = [0.0, 0.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(2, net.n_nodes());
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Trapped);
        assert!(out.is_empty());
    }

    #[test]
    fn extend_stops_in_the_goal_and_respects_the_step_bound() {
        let (mut geo, mut net) = toy(1);
        net.range = 100.0;
        let from = [1.0, 1.0];
        let to = [1.0, 9.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut out = ExtendPath::new(2, net.n_nodes());
        let status = ext.extend(
            &mut geo,
            &mut net,
            &from,
            &alpha,
            &to,
            |x| (x[1] - 3.0).abs() < 0.05,
            &mut out,
        );
        assert_eq!(status, ExtendStatus::GoalReached);
        assert!((out.last().unwrap()[1] - 3.0).abs() < 0.05);

        let mut ext = Extender::new(
            2,
            ExtendSettings {
                max_extend_m: Some(1.5),
                ..settings(RoutingUpdate::Lazy)
            },
        );
        let status = ext.extend(&mut geo, &mut net, &from, &alpha, &to, |_| false, &mut out);
        assert_eq!(status, ExtendStatus::Reached);
        assert!((out.last().unwrap()[1] - 2.5).abs() < 1e-12);
    }

    #[test]
    fn a_blocked_leader_ends_the_walk_only_when_asked() {
        // Robot 0 walks into the obstacle (surface at x = 3.8), robot 1 passes above it.
        let (mut geo, mut net) = toy(2);
        net.range = 100.0;
        net.tolerance = 100.0;
        let from = [1.0, 5.0, 1.0, 8.0];
        let to = [9.0, 5.0, 9.0, 8.0];
        let alpha = solved_alpha(&mut net, &from);
        let mut out = ExtendPath::new(4, net.n_nodes());
        let walk = |halt: Option<usize>, out: &mut ExtendPath| {
            let mut ext = Extender::new(
                4,
                ExtendSettings {
                    freeze_blocked: true,
                    halt_on_blocked: halt,
                    ..settings(RoutingUpdate::Lazy)
                },
            );
            let (mut g, mut n) = toy(2);
            n.range = 100.0;
            n.tolerance = 100.0;
            ext.extend(&mut g, &mut n, &from, &alpha, &to, |_| false, out)
        };
        // Frozen, robot 0 waits at the obstacle and robot 1 walks on to its target (the
        // walk did not reach `to`, so it only advanced).
        assert_eq!(walk(None, &mut out), ExtendStatus::Advanced);
        let last = out.last().unwrap().to_vec();
        assert!(
            last[0] <= 3.8 + 1e-9 && last[0] > 3.65,
            "robot 0 at {}",
            last[0]
        );
        assert!((last[2] - 9.0).abs() < 1e-12, "robot 1 at {}", last[2]);
        verify(&out, &from, &alpha, &mut geo, &mut net);
        // A robot that is not blocked does not halt anything.
        assert_eq!(walk(Some(1), &mut out), ExtendStatus::Advanced);
        assert!((out.last().unwrap()[2] - 9.0).abs() < 1e-12);
        // Halting on robot 0: the walk ends where it is blocked, robot 1 beside it.
        assert_eq!(walk(Some(0), &mut out), ExtendStatus::Advanced);
        let last = out.last().unwrap().to_vec();
        assert!(
            last[0] <= 3.8 + 1e-9 && last[0] > 3.65,
            "robot 0 at {}",
            last[0]
        );
        assert!((last[2] - last[0]).abs() < 1e-9, "robot 1 at {}", last[2]);
        verify(&out, &from, &alpha, &mut geo, &mut net);
    }
}
