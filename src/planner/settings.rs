//! The `[planner]` table: which parts of the planner run, and their budgets.
//!
//! The paper's planner is Alg. 1 (RRT over R^{2N}) with Alg. 2's lazy EXTEND
//! ([`RoutingUpdate::Lazy`]), eq. (5)'s robust routing ([`RoutingMethod::Robust`]) and a
//! sampler: uniform, goal-biased (eq. 7, p_g = [`PlannerSettings::goal_bias`]) or Alg. 3's
//! predicted goal (d̃_g = [`PlannerSettings::goal_region_m`]). Every other key switches or
//! budgets a part that goes beyond the paper; `docs/planner.md` says what each buys, with
//! the measurement that shows it. [`Preset`] names whole sets of defaults (`paper` switches
//! every such part off). [`PlannerSettings::validate`] checks every range, and
//! [`Planner::try_new`](super::Planner::try_new) refuses settings that fail it.

use serde::{Deserialize, Serialize};

use crate::routing::{RoutingMethod, RoutingSettings};

/// Which sampler RANDOMSTATE uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Uniform over the free space the team can reach.
    Uniform,
    /// Goal-biased, eq. (7).
    Goal,
    /// Predicted goal configuration, Alg. 3.
    Predicted,
    /// Alg. 3 plus samples along the predicted motion of the relay chain (beyond the
    /// paper; [`super::sampling::chain`]).
    #[default]
    Chain,
}

/// When EXTEND recomputes α.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RoutingUpdate {
    /// Only when the reliability of the current α drops below ε (Alg. 2, line 5).
    #[default]
    Lazy,
    /// At every step.
    Always,
}

/// How restart budgets grow ([`PlannerSettings::restart_iterations`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RestartSchedule {
    /// u·L_k, L Luby's sequence: many short attempts, a long one now and then; within a
    /// log factor of the best fixed cutoff for any distribution of search lengths, but
    /// it reaches long attempts late.
    Luby,
    /// u·1.5^k: a few short attempts, then ever longer ones, at most about 3× the work of
    /// one search of the needed length.
    #[default]
    Geometric,
}

impl RestartSchedule {
    /// The iteration budget of attempt `k` (0-based) for unit `u`.
    pub fn budget(self, u: u64, k: u64) -> u64 {
        match self {
            RestartSchedule::Luby => u.saturating_mul(luby(k + 1)),
            RestartSchedule::Geometric => {
                let b = u as f64 * 1.5f64.powi(k.min(200) as i32);
                if b >= u64::MAX as f64 {
                    u64::MAX
                } else {
                    b as u64
                }
            }
        }
    }
}

/// Luby's sequence L_i (i ≥ 1): 1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8, …
pub fn luby(i: u64) -> u64 {
    assert!(i >= 1, "Luby's sequence starts at 1");
    let mut i = i;
    loop {
        // The k with 2^(k-1) <= i < 2^k, i.e. the bit length of i.
        let k = 64 - i.leading_zeros();
        if i == (1u64 << k) - 1 {
            return 1u64 << (k - 1);
        }
        i -= (1u64 << (k - 1)) - 1;
    }
}

/// [`PlannerSettings::restart_iterations`] by default.
pub const DEFAULT_RESTART_ITERATIONS: u64 = 3000;

/// [`PlannerSettings::backtrack_iterations`] by default: long enough that a subtask
/// which is merely slow from its first start rarely shares it, and short against the
/// 2·10⁵ to 3·10⁵ iterations that the paper's 300 s allow at N = 7 or 8.
pub const DEFAULT_BACKTRACK_ITERATIONS: u64 = 25_000;

/// Solves of eq. (5) the goal search may spend by default
/// ([`PlannerSettings::goal_search_solves`]).
pub const DEFAULT_GOAL_SEARCH_SOLVES: usize = 1200;

/// The `[planner]` table. Every key is optional; `worlds/README.md` lists them with their
/// units and defaults, `docs/planner.md` explains the parts they switch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSettings {
    /// The preset these settings start from ([`Preset`]); the other keys of a world
    /// file's table override it. Default `relaynet`.
    pub preset: Preset,
    /// Sampler. Default `chain`.
    pub sampler: SamplerKind,
    /// α update policy. Default `lazy` (Alg. 2).
    pub routing_update: RoutingUpdate,
    /// Routing method of EXTEND's solves. Default `robust` (eq. 5).
    pub routing: RoutingMethod,
    /// Solver settings of those solves. Default [`RoutingSettings::planning`].
    pub routing_settings: RoutingSettings,
    /// Δx of Alg. 2: the largest displacement of any robot between two network checks,
    /// metres. Default 0.1.
    pub resolution_m: f64,
    /// p_g of eq. (7) and Alg. 3: probability of sampling the (predicted) goal region.
    /// Default 0.5.
    pub goal_bias: f64,
    /// d̃_g of Alg. 3: enlargement of each relay's path segment, metres. Default 1.0.
    pub goal_region_m: f64,
    /// Draw uniform samples over the free cells of the inflated grid that the team can
    /// reach; false draws each robot over the map's bounds, as Alg. 3's Uniform(X).
    /// Default true.
    pub sample_free_space: bool,
    /// `chain` sampler: probability of a sample along the chain's predicted motion (the
    /// rest come from Alg. 3's sampler). Default 0.5.
    pub chain_bias: f64,
    /// `chain` sampler: radius of the disk each robot is drawn in around its chain slot,
    /// metres. Default 0.5.
    pub chain_spread_m: f64,
    /// `chain` sampler: probability that an RRT iteration pushes the tree's frontier node
    /// along a route towards the guide ahead, instead of drawing a sample. Default 0.2.
    pub chain_push: f64,
    /// `chain` sampler: once a tree node's leader is within this distance of the goal
    /// around the walls, a goal tree rooted at a searched goal configuration x_g grows
    /// towards the tree's new nodes (0 disables), metres. Default 6.
    pub goal_tree_radius_m: f64,
    /// `chain` sampler: where the chain configuration at the goal is thin (a_Δ below
    /// `goal_tree_growth_below` along the search's route), the share of the RRT
    /// iterations that grow the goal tree towards a sample of its own and pull the
    /// forward tree towards its new node, the goal tree being rooted when each attempt
    /// begins. Elsewhere, and at 0, the goal tree grows only near the goal. Default 0.3.
    pub goal_tree_growth: f64,
    /// `chain` sampler: the chain configuration at the goal is thin, and the goal tree
    /// grows on its own (`goal_tree_growth`), below this a_Δ of eq. (5); 1 or more grows it
    /// wherever it can be rooted (rates are normalised, so a_Δ < 1). Above 0, because a
    /// chain at the edge (a_Δ = 0.000 at the benchmark's waypoint 7 for N = 3 at a_min =
    /// 0.31) is as hard to walk into as one that falls short; below the campus chains'
    /// least margin for teams of 12 to 32 (0.015, waypoint 3 on the shortest route for N =
    /// 12), where the chain leads into X_g and the growth's goal search (1 200 solves per
    /// attempt) would buy nothing. Default 0.01.
    pub goal_tree_growth_below: f64,
    /// `chain` sampler: clearance from walls of the paths the chain is laid along, on top
    /// of the robot radius, metres. Default 0.2.
    pub chain_clearance_m: f64,
    /// `chain` sampler: how many routes from the base to each goal the chain may be laid
    /// along (1 keeps the shortest). Once the shortest route's first attempt fails, the
    /// routes are scored by eq. (5)'s a_Δ at their chain configurations at the goal, and
    /// the best one, if it beats the shortest by 0.01, gets a start of its own beside it.
    /// Default 3.
    pub chain_routes: usize,
    /// `chain` sampler: hill-climbing moves on a_Δ for a guide configuration whose a_Δ is
    /// below 0.1 (0 disables). Default 60.
    pub chain_refine_iterations: usize,
    /// `chain` sampler: solves of eq. (5) the search for the goal tree's root x_g may
    /// spend; it stops early at a_Δ = 0.1. 0 hill-climbs x_g like a guide configuration
    /// instead. Default 1200.
    pub goal_search_solves: usize,
    /// Bound on the Euclidean joint-space length of one EXTEND, metres; absent walks to
    /// the sample as Alg. 2 does ("connect"). Default absent.
    pub max_extend_m: Option<f64>,
    /// Cell size of the occupancy grid that A*, the distance fields and free-space
    /// sampling run on, metres. Default 0.1.
    pub grid_resolution_m: f64,
    /// Iteration budget of one subtask besides its timeout; absent means only the
    /// timeout. Default absent.
    pub max_iterations: Option<u64>,
    /// Restart unit u: the search starts over from x_init with fresh trees and a fresh
    /// sampler after u·1.5^k RRT iterations of its k-th attempt ([`RestartSchedule`]);
    /// absent (or 0) never restarts. Counted in iterations, not seconds, so that a plan
    /// is the same on any machine. Default 3000.
    pub restart_iterations: Option<u64>,
    /// How the attempts grow: `geometric` (u·1.5^k) or `luby` (u·L_k). Default
    /// `geometric`.
    pub restart_schedule: RestartSchedule,
    /// Backtracking: once the first start of a subtask has had b RRT iterations (b this
    /// value), the previous subtask is re-planned with a fresh seed and its new end
    /// becomes one more start; another follows whenever every new start has had
    /// b·2^(k−1) iterations (k re-plans so far). The first start keeps half of the
    /// iterations. Needs restarts; never for a mission's first subtask; 0 never
    /// backtracks. Default [`DEFAULT_BACKTRACK_ITERATIONS`].
    pub backtrack_iterations: Option<u64>,
    /// Shortcut the solved path, every shortcut verified by EXTEND. Default true.
    pub smoothing: bool,
    /// Shortcut attempts. Default 100.
    pub smoothing_iterations: usize,
    /// EXTEND stops a robot whose swept disk hits an obstacle and walks on with the
    /// others (a kink state records the turn); a walk whose leader is blocked ends there.
    /// Without it, a walk ends at the first collision, as in Alg. 2. Default true.
    pub freeze_blocked_robots: bool,
    /// When a re-solved α does not hold one step back (a handover failure), EXTEND tries
    /// blends of the old and the new α that hold at both states before it stops.
    /// Default true.
    pub blend_handover: bool,
    /// When no blend saves a handover, EXTEND solves eq. (5) jointly at both states for
    /// one α that certifies both. Default true.
    pub joint_handover: bool,
    /// Where lazy EXTEND needs a new α, try the last few solved α first
    /// ([`super::handover::AlphaCache`]) before a solve of eq. (5); false re-solves (5)
    /// every time, as Alg. 2 line 7. Default true.
    pub alpha_cache: bool,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            preset: Preset::Relaynet,
            sampler: SamplerKind::Chain,
            routing_update: RoutingUpdate::Lazy,
            routing: RoutingMethod::Robust,
            routing_settings: RoutingSettings::planning(),
            resolution_m: 0.1,
            goal_bias: 0.5,
            goal_region_m: 1.0,
            sample_free_space: true,
            chain_bias: 0.5,
            chain_spread_m: 0.5,
            chain_push: 0.2,
            goal_tree_radius_m: 6.0,
            goal_tree_growth: 0.3,
            goal_tree_growth_below: 0.01,
            chain_clearance_m: 0.2,
            chain_routes: 3,
            chain_refine_iterations: 60,
            goal_search_solves: DEFAULT_GOAL_SEARCH_SOLVES,
            max_extend_m: None,
            grid_resolution_m: 0.1,
            max_iterations: None,
            restart_iterations: Some(DEFAULT_RESTART_ITERATIONS),
            restart_schedule: RestartSchedule::Geometric,
            backtrack_iterations: Some(DEFAULT_BACKTRACK_ITERATIONS),
            smoothing: true,
            smoothing_iterations: 100,
            freeze_blocked_robots: true,
            blend_handover: true,
            joint_handover: true,
            alpha_cache: true,
        }
    }
}

/// One range rule: the key, its value, the test it must pass, and the rule in words.
type RangeCheck = (&'static str, f64, fn(f64) -> bool, &'static str);

/// A `[planner]` value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("planner.{key}: {problem}")]
pub struct PlannerSettingsError {
    /// The key, e.g. `resolution_m`.
    pub key: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl PlannerSettings {
    /// Checks every range (the world loader and [`super::Planner::try_new`] call this).
    pub fn validate(&self) -> Result<(), PlannerSettingsError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let probability = |v: f64| (0.0..=1.0).contains(&v);
        let checks: [RangeCheck; 11] = [
            (
                "resolution_m",
                self.resolution_m,
                positive,
                "must be a positive length",
            ),
            (
                "goal_bias",
                self.goal_bias,
                probability,
                "must be a probability in [0, 1]",
            ),
            (
                "goal_region_m",
                self.goal_region_m,
                non_negative,
                "must be ≥ 0",
            ),
            (
                "chain_bias",
                self.chain_bias,
                probability,
                "must be a probability in [0, 1]",
            ),
            (
                "goal_tree_radius_m",
                self.goal_tree_radius_m,
                non_negative,
                "must be ≥ 0",
            ),
            (
                "goal_tree_growth",
                self.goal_tree_growth,
                probability,
                "must be a probability in [0, 1]",
            ),
            (
                "goal_tree_growth_below",
                self.goal_tree_growth_below,
                f64::is_finite,
                "must be a finite number (1 or more: wherever the goal tree can be rooted)",
            ),
            (
                "chain_push",
                self.chain_push,
                probability,
                "must be a probability in [0, 1]",
            ),
            (
                "chain_spread_m",
                self.chain_spread_m,
                non_negative,
                "must be ≥ 0",
            ),
            (
                "chain_clearance_m",
                self.chain_clearance_m,
                non_negative,
                "must be ≥ 0",
            ),
            (
                "grid_resolution_m",
                self.grid_resolution_m,
                positive,
                "must be a positive length",
            ),
        ];
        for (key, value, ok, rule) in checks {
            if !ok(value) {
                return Err(PlannerSettingsError {
                    key,
                    problem: format!("{value} {rule}"),
                });
            }
        }
        if self.chain_routes == 0 {
            return Err(PlannerSettingsError {
                key: "chain_routes",
                problem: "0 routes: at least 1 (the shortest path) is needed".into(),
            });
        }
        if let Some(m) = self.max_extend_m
            && !positive(m)
        {
            return Err(PlannerSettingsError {
                key: "max_extend_m",
                problem: format!("{m} must be a positive length"),
            });
        }
        Ok(())
    }
}

/// A named set of `[planner]` defaults (`[planner] preset`, `--preset`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Alg. 1–3 of the paper with no extension.
    Paper,
    /// relaynet's planner: Alg. 1–3 with every extension.
    #[default]
    Relaynet,
}

impl Preset {
    /// Every preset, in the order the bench lists them.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Relaynet];

    /// The preset's name as a world file spells it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Relaynet => "relaynet",
        }
    }

    /// The preset of `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Puts one setting out of range.
    type Spoil = fn(&mut PlannerSettings);

    #[test]
    fn every_range_is_checked_and_named() {
        assert_eq!(PlannerSettings::default().validate(), Ok(()));
        let cases: [(&str, Spoil); 13] = [
            ("resolution_m", |s| s.resolution_m = 0.0),
            ("goal_bias", |s| s.goal_bias = 1.5),
            ("goal_region_m", |s| s.goal_region_m = -1.0),
            ("chain_bias", |s| s.chain_bias = f64::NAN),
            ("goal_tree_radius_m", |s| {
                s.goal_tree_radius_m = f64::INFINITY
            }),
            ("goal_tree_growth", |s| s.goal_tree_growth = 1.2),
            ("goal_tree_growth_below", |s| {
                s.goal_tree_growth_below = f64::NAN
            }),
            ("chain_push", |s| s.chain_push = -0.1),
            ("chain_spread_m", |s| s.chain_spread_m = -0.5),
            ("chain_clearance_m", |s| s.chain_clearance_m = -0.2),
            ("grid_resolution_m", |s| s.grid_resolution_m = -0.1),
            ("chain_routes", |s| s.chain_routes = 0),
            ("max_extend_m", |s| s.max_extend_m = Some(0.0)),
        ];
        for (key, spoil) in cases {
            let mut s = PlannerSettings::default();
            spoil(&mut s);
            let err = s.validate().expect_err(key);
            assert_eq!(err.key, key);
            assert!(err.to_string().starts_with(&format!("planner.{key}: ")));
        }
    }
}
