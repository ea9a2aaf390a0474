//! Robust routing (Sec. II-C, eq. 5): the routing fractions α that keep every robot's
//! end-to-end rate above its requirement with probability ε, with the most slack a_Δ.
//!
//! # Model
//! Nodes 0 (the operating center, the sink of the single flow) and 1..N (robots). Robot i
//! spends the fraction α_ij of its time sending to node j over a link of random rate R_ij
//! with mean R̄_ij and variance R̃_ij. Its end-to-end rate (eq. 1) has
//!
//! - mean `ā_i = Σ_j α_ij R̄_ij − Σ_{j≥1} α_ji R̄_ji`,
//! - variance, in the paper's form (every directed link independent,
//!   [`Variance::Independent`], the default), `ã_i = Σ_j α_ij² R̃_ij + Σ_{j≥1} α_ji² R̃_ji`.
//!
//! **Reciprocal variance** ([`RoutingSettings::variance`] = [`Variance::Reciprocal`];
//! beyond the paper). The channel is reciprocal: one fading draw F of eq. (4) serves both
//! directions of a pair, so R_ij and R_ji are one random variable (the radio model's R̄
//! and R̃ are symmetric, and the simulator's truth channel draws one rate per unordered
//! pair, `src/sim/channel.rs`). Robot i's terms of a robot–robot pair are then
//! `α_ij R_ij − α_ji R_ji`, whose variance is `(α_ij √R̃_ij − α_ji √R̃_ji)²`, that is
//! `(α_ij − α_ji)² R̃_ij` for symmetric R̃ (for R_ij and R_ji perfectly correlated in
//! general); the sink link keeps `α_i0² R̃_i0`:
//!
//! ```text
//! ã_i = α_i0² R̃_i0 + Σ_{j≥1} (α_ij √R̃_ij − α_ji √R̃_ji)².
//! ```
//!
//! A pair that carries flow one way only gives the same term in both forms; one that
//! carries flow both ways (a *two-way flow*, α_ij > 0 and α_ji > 0) has a smaller
//! variance in the reciprocal form, so the reciprocal feasible set contains the
//! independent one and its optimal a_Δ is at least as large. With symmetric R̄ and R̃
//! (the radio model's) the two optima are *equal*: replacing a two-way flow by its net
//! one-way flow, `(α_ij − m, α_ji − m)` with `m = min(α_ij, α_ji)`, keeps every ā and the
//! reciprocal ã, frees time in both budgets, and leaves no two-way flow, where the two
//! forms agree. The forms then differ only on an α that routes both ways (an optimal α
//! is not unique, and one that is slack at some robots may do so there), which the
//! planner evaluates at other configurations along a motion, and on asymmetric rates
//! (`relaynet route` instances), where the reciprocal form reads R_ij and R_ji as
//! perfectly correlated and a two-way flow can hedge. The form holds in every
//! solve (dense, generated columns, joint) and in every closed-form evaluation of an α
//! ([`robust_margin`], [`end_to_end_moments`], [`reliability`]), so the reported a_Δ is
//! certified under it; the baselines (`Discounted`, `SingleRoute`) choose α without a
//! variance, and their margins are reported in the settings' form.
//!
//! In Gaussian form the chance constraint `P[a_i ≥ a_i,min + a_Δ] ≥ ε` of eq. (5) is the
//! second-order cone `ā_i − a_i,min − a_Δ ≥ κ √ã_i` with `κ = Φ⁻¹(ε)` (κ > 0 for
//! ε ∈ (0.5, 1)). The SOCP solved here is
//!
//! ```text
//! maximise a_Δ  over α_ij ≥ 0 (i = 1..N, j = 0..N, j ≠ i), a_Δ free
//! s.t.     ā_i − a_i,min − a_Δ ≥ κ ‖(√R̃_e α_e)_{e ∋ i}‖₂   for every robot i
//!          Σ_j α_ij ≤ 1                                   for every robot i
//! ```
//!
//! one cone of dimension 1 + (number of kept links touching i) per robot. In the
//! reciprocal form the cone of robot i has one entry `√R̃_ij α_ij − √R̃_ji α_ji` per robot
//! j with a kept link to or from i (and `√R̃_i0 α_i0` for the sink link): still a
//! second-order cone, with fewer rows. With
//! [`RoutingSettings::half_duplex`] the budget becomes `Σ_j α_ij + Σ_j α_ji ≤ 1` (a robot
//! cannot receive while it sends). Links with `R̄_ij < r_min` are pruned (the paper's
//! reduction of the N² term). Because α ≤ 1 bounds every ā_i, the optimum is finite; it is
//! reported even when negative, and the configuration is feasible iff `a_Δ* ≥ 0`.
//!
//! Every method reports as `a_delta` the robust margin
//! `min_i (ā_i − a_i,min − κ√ã_i)` of the α it returns ([`robust_margin`], with ã_i in the
//! settings' form), so the methods compare on one scale and the reported value is exactly
//! certified by the returned α.
//!
//! # Methods ([`RoutingMethod`])
//! - `Robust`: the SOCP above, solved with Clarabel over every kept link at once
//!   ([`Columns::Dense`], the reference and [`RoutingSettings::default`]'s), or by column
//!   generation over links ([`Columns::Generated`], `columns.rs`; the planner's for teams
//!   of 20 or more): the SOCP on a working set of links, the dual pricing every left-out
//!   link, links that can raise a_Δ added, until none can. The
//!   result is the dense optimum within the solver's tolerance, certified by an upper bound
//!   from the duals ([`RoutingStats::last_bound`]), in either variance form. Problems over
//!   at most [`RoutingSettings::dense_max_links`] links (the planner's: 56) are solved by
//!   a primal–dual interior-point method of our own instead (`ipm.rs`; beyond the paper):
//!   the same conic form and dual convention, a Cholesky factorisation of the normal
//!   matrix in place of Clarabel's sparse KKT solves, 2 to 4 times faster for up to 6
//!   robots. Larger problems, up to [`RoutingSettings::lowrank_max_links`] (the planner's:
//!   every one), are solved by the same method with the normal matrix split into a block
//!   diagonal over the links plus a term of rank about 3N (`ipm/lowrank.rs`), 1.2 to 3.2
//!   times faster than Clarabel from 8 to 32 robots. Clarabel solves where the method
//!   does not converge.
//! - `Discounted`: the paper's "simple way". Each link is discounted to
//!   `R̂_ij = R̄_ij − k√R̃_ij` (k = [`RoutingSettings::discount_k`], default κ), links with
//!   `R̂ ≤ 0` are dropped, and the deterministic LP `max a_Δ s.t. Σ_j α_ij R̂_ij −
//!   Σ_j α_ji R̂_ji ≥ a_i,min + a_Δ, Σ_j α_ij ≤ 1, α ≥ 0` is solved with Clarabel.
//! - `SingleRoute`: one path per robot to the sink, the maximum-bottleneck (widest-path)
//!   tree for `R̂`, each robot sending its own demand plus its subtree's with the largest
//!   common slack that keeps α ≤ 1 (the discounted LP restricted to that tree; see
//!   `single_route.rs` for the exact rule). Closed form, no solver.
//!
//! # Performance
//! A [`RoutingProblem`] is a workspace for one N. The conic structure (`pattern.rs`)
//! depends only on the kept link set, so it is cached by pruning mask (LRU,
//! [`RoutingSettings::max_patterns`]) together with the Clarabel solver built on it. A new
//! instance with a cached mask rewrites the nonzero values of `A` and `b` in place and
//! re-solves that solver (`update_A`, `update_b`), which skips Clarabel's setup (data copy,
//! KKT assembly, AMD ordering, symbolic factorisation). The cone rows are divided by the
//! largest kept R̄, so the data are O(1) in any rate unit, and Clarabel's Ruiz
//! equilibration is off by default ([`RoutingSettings::equilibrate`]).
//! [`reliability`] and [`end_to_end_moments`] evaluate a fixed α in closed form and
//! allocate nothing; [`RoutingProblem::solve_into`] reuses the caller's α.
//!
//! What each choice buys, and the variant of `cargo bench --bench routing` that measures
//! it (the bench's doc gives its figures; the README's routing speed table compares the
//! whole solve with cvxpy and with Clarabel called from Python,
//! `scripts/compare_solvers.py --count 100`):
//!
//! - **Equilibration off, rows scaled to the largest rate**: fewer interior-point
//!   iterations than Clarabel's Ruiz equilibration on the same instances (`warm` against
//!   `warm_equilibrated`).
//! - **Structure reuse**: a warm solve skips the setup but for the data update (`warm`
//!   against `rebuild` and `cold`). With equilibration on, the workspace recomputes the
//!   scaling for the new values ([`RoutingSettings::reequilibrate`]), as a fresh solver
//!   would; Clarabel's own `update_*` keeps the first instance's scaling
//!   (`warm_equilibrated_stale`).
//! - **Planning tolerances** ([`RoutingSettings::planning`], 1e-6, no iterative
//!   refinement): fewer iterations, each without the refinement's extra KKT solves
//!   (`warm_tol1e-6`, `warm_tol1e-6_unrefined`, `planning`), for a_Δ within 2e-6 (test
//!   `planning_settings_lose_almost_no_slack`).
//! - **Pruning** (`r_min`): links with `R̄ < r_min` leave the problem, so each cone is
//!   smaller (`warm_rmin0`, `warm`, `warm_rmin0.1`). Weak but steady links can carry some
//!   flow, so pruning them can lower a_Δ, and a high r_min changes the mask, hence the
//!   pattern, more often along a motion.
//!
//! **Screening by dual certificates** (`dual.rs`, [`RoutingProblem::proves_infeasible`],
//! [`RoutingSettings::certificates`]). The dual solution (λ, μ) of a solve with
//! a_Δ* < 0 gives a bound B(λ, μ; R̄, R̃) ≥ a_Δ* at *any* rates, for O(N²) work. EXTEND
//! asks for it ahead of each solve; when some kept certificate gives B < 0 the solve is
//! skipped, and its decision (a_Δ < 0, stop) is the one the solve would have taken, so
//! plans are unchanged bit for bit. `docs/planner.md` gives the share of solves it saves
//! in a mission.
//!
//! **Solves that decide** ([`RoutingProblem::decide_into`],
//! [`RoutingProblem::decide_pair_into`]). Every iterate of the interior-point method has a
//! dual point z in the cone's interior, and the same bound holds for it
//! (`Pattern::bound`, which reads the pattern's own rows, so it serves joint solves too).
//! A caller that asks only whether a_Δ* reaches a threshold τ (EXTEND's re-solves and
//! joint solves: τ = 0; the moves of the chain sampler's goal search: τ = the best a_Δ so
//! far) gets a solve that stops once B(z) < τ, with α = 0 and the bound as a_Δ
//! ([`RoutingStatus::Below`]); a stop below 0 keeps its certificate for the screen.
//! Where a_Δ* ≥ τ the solve runs to the optimum, so every decision, and the plan, is the
//! one a solve to the optimum gives ([`RoutingSettings::early_stop`] turns it off).
//!
//! **Joint solves** ([`RoutingProblem::solve_pair_into`]). For two configurations A and
//! B, the SOCP above with both configurations' cone blocks over the same α and a_Δ
//! maximises `min(margin at A, margin at B)`. EXTEND solves it where the α re-solved at
//! x_k does not hold at x_{k−1} (a handover failure, [`crate::planner::handover`]). Its
//! patterns are cached apart, keyed by the union of the two link sets.

mod columns;
mod dual;
mod eval;
mod ipm;
mod pattern;
mod single_route;

use clarabel::solver::traits::ProblemData;
use clarabel::solver::{DefaultSettings, DefaultSolution, DefaultSolver, IPSolver, SolverStatus};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub use columns::SUPPORT_MIN;
use columns::{Pricing, best_links};
pub use dual::DualCertificate;
pub use eval::{end_to_end_moments, node_rate, reliability, robust_margin, two_way_pairs};
use ipm::{InteriorPoint, IpmSettings, Newton, Outcome};
use pattern::{Duals, Pattern, link_bit, mask_words, set_bit};
use single_route::{TreeScratch, single_route_alpha};

use crate::stats::norm_ppf;

/// Which routing the planner uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RoutingMethod {
    /// The SOCP of eq. (5).
    #[default]
    Robust,
    /// The paper's "simple way": discount each link to R̄ − k√R̃, an LP.
    Discounted,
    /// One path per node by maximum bottleneck of R̄ − k√R̃.
    SingleRoute,
}

/// How the SOCP of eq. (5) is solved (`Robust`; the LP and the joint solve are always
/// dense).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Columns {
    /// One solve over every link that survives pruning.
    #[default]
    Dense,
    /// Column generation over links (`columns.rs`): solves on a working set of links
    /// priced by the dual until no left-out link can raise a_Δ. The same optimum within
    /// the solver's tolerance, certified by an upper bound
    /// ([`RoutingStats::last_bound`]).
    Generated,
}

/// How ã_i of eq. (1) combines the two directions of a robot–robot link (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Variance {
    /// The paper's: every directed link independent,
    /// `ã_i = Σ_j α_ij² R̃_ij + Σ_{j≥1} α_ji² R̃_ji`.
    #[default]
    Independent,
    /// One fading draw serves R_ij and R_ji (beyond the paper):
    /// `ã_i = α_i0² R̃_i0 + Σ_{j≥1} (α_ij √R̃_ij − α_ji √R̃_ji)²`.
    Reciprocal,
}

/// Outcome of one solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RoutingStatus {
    /// Solved to tolerance.
    Optimal,
    /// Solved to reduced tolerance.
    AlmostOptimal,
    /// The solver reported infeasibility (should not happen: a_Δ is free).
    Infeasible,
    /// The solver failed (numerics, iteration limit).
    SolverFailed,
    /// A solve that asked whether a_Δ* reaches a threshold
    /// ([`RoutingProblem::decide_into`]) stopped when a dual bound proved it below; α is
    /// 0 and a_Δ is that bound.
    Below,
}

/// The solution of eq. (5) for one configuration.
#[derive(Clone, Debug)]
pub struct RoutingSolution {
    /// Solver outcome.
    pub status: RoutingStatus,
    /// a_Δ*: the configuration is feasible iff ≥ 0. The robust margin [`robust_margin`]
    /// of `alpha`, also when the solver failed (then a lower bound); with
    /// [`RoutingStatus::Below`] an upper bound on a_Δ*, below the caller's threshold.
    pub a_delta: f64,
    /// α ((N+1)×(N+1), row 0 zero, diagonal zero).
    pub alpha: DMatrix<f64>,
}

impl RoutingSolution {
    /// An empty solution for N robots (status `SolverFailed`, a_Δ = −∞, α = 0), to be
    /// filled by [`RoutingProblem::solve_into`].
    pub fn empty(n_robots: usize) -> Self {
        Self {
            status: RoutingStatus::SolverFailed,
            a_delta: f64::NEG_INFINITY,
            alpha: DMatrix::zeros(n_robots + 1, n_robots + 1),
        }
    }
}

/// Bad routing input or settings.
#[derive(Debug, thiserror::Error)]
pub enum RoutingError {
    /// Anything else wrong with the input, with a message.
    #[error("{0}")]
    Input(String),
    /// A matrix or vector has the wrong size for the problem's N.
    #[error("{what} is {found} but {n_robots} robots need {expected}")]
    Size {
        /// Which input (`rbar`, `rvar`, `a_min`).
        what: &'static str,
        /// The size found, e.g. `3x3`.
        found: String,
        /// The size required, e.g. `4x4`.
        expected: String,
        /// N.
        n_robots: usize,
    },
    /// ε outside the open interval (0.5, 1), or NaN.
    #[error("eps = {0} is outside (0.5, 1): the Gaussian chance constraint needs Φ⁻¹(ε) > 0")]
    Eps(f64),
    /// A NaN or infinite entry.
    #[error("{what}[{i}][{j}] = {value} is not finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
        /// Row.
        i: usize,
        /// Column (0 for vectors).
        j: usize,
        /// The value.
        value: f64,
    },
    /// A negative mean rate or variance.
    #[error("{what}[{i}][{j}] = {value} is negative")]
    Negative {
        /// Which input.
        what: &'static str,
        /// Row.
        i: usize,
        /// Column.
        j: usize,
        /// The value.
        value: f64,
    },
    /// The problem has no robots: a_Δ would be unbounded.
    #[error("routing needs at least one robot")]
    NoRobots,
    /// A settings field is out of range.
    #[error("routing settings: {0}")]
    Settings(String),
}

/// Solver settings of eq. (5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A world file's table fills missing keys from the planning settings, which is what the
// planner runs with when the table is absent.
#[serde(default = "RoutingSettings::planning", deny_unknown_fields)]
pub struct RoutingSettings {
    /// Links with R̄ below this are pruned. Default 0.01.
    pub r_min: f64,
    /// Half-duplex variant: Σ_j α_ij + Σ_j α_ji ≤ 1. Default false.
    pub half_duplex: bool,
    /// The method [`RoutingProblem::solve`] uses. Default `robust`. Not a world-file key:
    /// the planner's method is `[planner] routing`, and `relaynet route` takes `--method`.
    #[serde(skip)]
    pub method: RoutingMethod,
    /// Discount k of the baselines (R̂ = R̄ − k√R̃); `None` uses κ = Φ⁻¹(ε). Default None.
    pub discount_k: Option<f64>,
    /// Clarabel's absolute duality-gap tolerance. Default 1e-8 (1e-6 in
    /// [`planning`](Self::planning)).
    pub tol_gap_abs: f64,
    /// Clarabel's relative duality-gap tolerance. Default 1e-8 (1e-6 in planning).
    pub tol_gap_rel: f64,
    /// Clarabel's feasibility tolerance. Default 1e-8 (1e-6 in planning).
    pub tol_feas: f64,
    /// Clarabel's iteration limit. Default 100.
    pub max_iter: u32,
    /// Keep the Clarabel solver of each cached pattern and only update its values.
    /// Default true; false rebuilds the solver at every solve (the bench's `rebuild`).
    pub reuse_solver: bool,
    /// Clarabel's Ruiz equilibration. Default false: the cone rows are already scaled to
    /// the largest kept R̄ (rates and α are then O(1)), and equilibration costs
    /// iterations on radio-like instances (`cargo bench --bench routing`, variant
    /// `warm_equilibrated`).
    pub equilibrate: bool,
    /// With `equilibrate`, on a value update, recompute Clarabel's equilibration from the new values (as a
    /// fresh solver would) instead of reusing the scaling of the first values. Default
    /// true.
    pub reequilibrate: bool,
    /// How many pruning patterns (with their solvers) to keep, least recently used
    /// evicted first. Default 8.
    pub max_patterns: usize,
    /// Clarabel's iterative refinement of each KKT solve (to 1e-13). Default true;
    /// false in [`planning`](Self::planning) (see there).
    pub iterative_refinement: bool,
    /// How many dual certificates of recent infeasible SOCP solves (a_Δ* < 0) to keep
    /// for [`RoutingProblem::proves_infeasible`]. Default 32; 0 turns the screen off.
    pub certificates: usize,
    /// Decisions ([`RoutingProblem::decide_into`], [`RoutingProblem::decide_pair_into`])
    /// stop once an iterate's dual bound is below their threshold; false solves them to
    /// the optimum like every other solve (the answers, and plans, are the same).
    /// Default true.
    pub early_stop: bool,
    /// How the robust SOCP is solved: every kept link at once, or column generation over
    /// links. Default `dense`.
    pub columns: Columns,
    /// With `generated` columns: each robot's best out-links by R̄ in the first working
    /// set. Default 2.
    pub columns_initial: usize,
    /// With `generated` columns: the first working set also holds the links whose reduced
    /// cost at the last column-generation solve's duals is above −`columns_slack` times
    /// the largest R̄ (besides the links its α used). Default 1e-3; 0 leaves them out.
    pub columns_slack: f64,
    /// With `generated` columns: at most this many of a sender's links enter the working
    /// set per round, those of largest reduced cost. Default 16.
    pub columns_add: usize,
    /// With `generated` columns: rounds before the dense problem is solved instead.
    /// Default 30.
    pub columns_max_rounds: u32,
    /// With `generated` columns: teams of fewer robots are solved dense, which is faster
    /// there (`cargo bench --bench routing -- routing_chain`). Default 12.
    pub columns_min_robots: usize,
    /// The form of the variance ã_i in the SOCP and in every closed-form evaluation of an
    /// α (margin, moments, reliability). Default `independent` (the paper's).
    pub variance: Variance,
    /// Problems over at most this many links are solved by the dense interior-point
    /// method of `ipm.rs` (a Cholesky factorisation of the normal matrix) instead of
    /// Clarabel, which then solves only where that method does not converge. Default 0
    /// (Clarabel everywhere); [`PLANNING_DENSE_MAX_LINKS`] in [`planning`](Self::planning).
    pub dense_max_links: usize,
    /// Problems over more than `dense_max_links` and at most this many links are solved
    /// by the same interior-point method with H split into diagonal plus low rank
    /// (`ipm/lowrank.rs`), whose cost grows with the robots rather than the links (the
    /// SOCP only; the discounted LP goes to Clarabel). Default 0 (off);
    /// [`PLANNING_LOWRANK_MAX_LINKS`] in [`planning`](Self::planning).
    pub lowrank_max_links: usize,
}

impl Default for RoutingSettings {
    fn default() -> Self {
        Self {
            r_min: 0.01,
            half_duplex: false,
            method: RoutingMethod::Robust,
            discount_k: None,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            max_iter: 100,
            reuse_solver: true,
            equilibrate: false,
            reequilibrate: true,
            max_patterns: 8,
            iterative_refinement: true,
            certificates: 32,
            early_stop: true,
            columns: Columns::Dense,
            columns_initial: 2,
            columns_slack: 1e-3,
            columns_add: 16,
            columns_max_rounds: 30,
            columns_min_robots: 12,
            variance: Variance::Independent,
            dense_max_links: 0,
            lowrank_max_links: 0,
        }
    }
}

/// The planner solves eq. (5) by column generation for teams of this many robots or more
/// ([`RoutingSettings::planning`]).
pub const PLANNING_COLUMNS_MIN_ROBOTS: usize = 20;

/// The planner solves problems over at most this many links (every team of up to 7
/// robots) by the dense interior-point method of `ipm.rs` ([`RoutingSettings::planning`]).
pub const PLANNING_DENSE_MAX_LINKS: usize = 56;

/// The planner solves larger problems, up to this many links (every team of up to 1000
/// robots), by the interior-point method with the low-rank Newton solve
/// ([`RoutingSettings::planning`]).
pub const PLANNING_LOWRANK_MAX_LINKS: usize = 1_000_000;

impl RoutingSettings {
    /// Settings for planning, the defaults of the planner and of a world file's
    /// `[planner.routing_settings]`: gap and feasibility tolerances 1e-6 instead of 1e-8,
    /// and no iterative refinement of the KKT solves (Clarabel refines each one to
    /// 1e-13, far below a 1e-6 stop). On 300 random radio-like instances per N
    /// (`planning_settings_lose_almost_no_slack`), a_Δ stays within 2e-6 of that of
    /// tight tolerances. `cargo bench --bench routing` measures the time per solve with the
    /// default (`warm`), with the tolerances alone (`warm_tol1e-6`) and without refinement
    /// as well (`warm_tol1e-6_unrefined`). The reported a_Δ is the exact
    /// margin of the returned α, so looser settings can only under-report the slack,
    /// never certify an infeasible configuration.
    ///
    /// Teams of [`PLANNING_COLUMNS_MIN_ROBOTS`] robots or more solve by column generation
    /// (the same optimum, certified), which is faster there and not below
    /// (`docs/routing.md` has the measurements); smaller teams, and so every golden plan,
    /// solve dense. Problems over at most [`PLANNING_DENSE_MAX_LINKS`] links solve by the
    /// dense interior-point method (`ipm.rs`), 2 to 4 times faster than Clarabel for
    /// teams of up to 6 robots, and larger ones by the same method with the low-rank
    /// Newton solve, 1.2 to 3.2 times faster than Clarabel from 8 to 32 robots
    /// (`docs/routing.md`).
    pub fn planning() -> Self {
        Self {
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            tol_feas: 1e-6,
            iterative_refinement: false,
            columns: Columns::Generated,
            columns_min_robots: PLANNING_COLUMNS_MIN_ROBOTS,
            dense_max_links: PLANNING_DENSE_MAX_LINKS,
            lowrank_max_links: PLANNING_LOWRANK_MAX_LINKS,
            ..Self::default()
        }
    }

    /// The interior-point method's Newton solve for a problem over `links` links (of the
    /// discounted LP with `lp`), or None for Clarabel. The LP keeps to the dense solve:
    /// with no deviation rows, D is the α ≥ 0 rows' alone, and near a degenerate optimum
    /// it spreads too far for the low-rank solve (one solve in 20 at N = 10 fails).
    fn newton(&self, links: usize, lp: bool) -> Option<Newton> {
        if links <= self.dense_max_links {
            Some(Newton::Dense)
        } else if !lp && links <= self.lowrank_max_links {
            Some(Newton::LowRank)
        } else {
            None
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), RoutingError> {
        let bad = |m: String| Err(RoutingError::Settings(m));
        if self.r_min.is_nan() {
            return bad("r_min is NaN".into());
        }
        if let Some(k) = self.discount_k
            && !(k.is_finite() && k >= 0.0)
        {
            return bad(format!("discount_k = {k} must be finite and ≥ 0"));
        }
        for (name, v) in [
            ("tol_gap_abs", self.tol_gap_abs),
            ("tol_gap_rel", self.tol_gap_rel),
            ("tol_feas", self.tol_feas),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return bad(format!("{name} = {v} must be in (0, 1)"));
            }
        }
        if self.max_iter == 0 {
            return bad("max_iter must be ≥ 1".into());
        }
        if self.max_patterns == 0 {
            return bad("max_patterns must be ≥ 1".into());
        }
        if !(self.columns_slack.is_finite() && self.columns_slack >= 0.0) {
            return bad(format!(
                "columns_slack = {} must be finite and ≥ 0",
                self.columns_slack
            ));
        }
        for (name, v) in [
            ("columns_initial", self.columns_initial),
            ("columns_add", self.columns_add),
            ("columns_max_rounds", self.columns_max_rounds as usize),
        ] {
            if v == 0 {
                return bad(format!("{name} must be ≥ 1"));
            }
        }
        Ok(())
    }
}

/// Counters of a [`RoutingProblem`], for benchmarks and reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RoutingStats {
    /// Calls that reached a solver or the single-route rule.
    pub solves: u64,
    /// Conic structures built (pattern cache misses).
    pub pattern_builds: u64,
    /// Clarabel solvers set up.
    pub solver_builds: u64,
    /// Interior-point iterations, summed.
    pub iterations: u64,
    /// Interior-point iterations of the last solve.
    pub last_iterations: u32,
    /// The solver's own a_Δ (its last iterate) of the last conic solve, before α is
    /// projected onto the constraints; NaN when no solver ran.
    pub last_solver_a_delta: f64,
    /// Wall time of the last conic solve spent outside Clarabel's iterations: pruning
    /// mask, pattern lookup or build, value fill, solver setup or value update, and with
    /// generated columns the pricing.
    pub last_setup_secs: f64,
    /// Wall time of Clarabel's `solve()` in the last conic solve (summed over its rounds).
    pub last_iterate_secs: f64,
    /// Clarabel solves of the last conic solve: 1 for a dense one, the rounds of column
    /// generation (a dense fallback counts as one more), 0 when no solver ran.
    pub last_rounds: u32,
    /// Links of the last conic solve's final pattern: the kept links of a dense solve, the
    /// working set at the optimum with generated columns.
    pub last_links: usize,
    /// With generated columns, the certified upper bound B ≥ a_Δ* on the full problem's
    /// optimum from the last solve's duals (`columns.rs`); the reported a_Δ is a lower
    /// bound, so `last_bound − a_delta` bounds the slack left. For a decision that
    /// stopped ([`RoutingStatus::Below`]), the bound it stopped at. NaN otherwise.
    pub last_bound: f64,
    /// Column-generation rounds, summed.
    pub rounds: u64,
    /// Column-generation solves that reached `columns_max_rounds` (or whose round failed)
    /// and were solved dense.
    pub dense_fallbacks: u64,
    /// Solves of the interior-point method (`dense_max_links`, `lowrank_max_links`)
    /// that did not converge and were solved by Clarabel.
    pub ipm_fallbacks: u64,
    /// Calls of [`RoutingProblem::proves_infeasible`].
    pub screens: u64,
    /// Of those, the ones a dual certificate proved infeasible (a solve saved).
    pub screened: u64,
    /// Decisions ([`RoutingProblem::decide_into`], [`RoutingProblem::decide_pair_into`])
    /// that stopped once an iterate's dual bound fell below their threshold.
    pub stopped: u64,
    /// Joint solves at two configurations ([`RoutingProblem::solve_pair_into`]), also
    /// counted in `solves`.
    pub pair_solves: u64,
}

/// How far a solve goes: to the optimum, or only until it is known whether a_Δ* reaches
/// a threshold ([`RoutingProblem::decide_into`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum SolveTo {
    Optimum,
    Above(f64),
}

/// What a solve on one pattern found.
enum Solved {
    /// A solution, on the cached pattern of this index.
    At(usize),
    /// A dual bound below the decision's threshold; `certificate` when it proves
    /// a_Δ* < 0 at one configuration and is in the certificates' scratch.
    Below { certificate: bool },
}

impl RoutingStats {
    /// Counts one solver run over `links` links that took `iterations` iterations.
    fn count_round(&mut self, links: usize, iterations: u32) {
        self.last_rounds += 1;
        self.last_links = links;
        self.last_iterations += iterations;
        self.iterations += u64::from(iterations);
    }
}

/// How far below zero a certificate's bound must be to screen a configuration out.
const CERTIFICATE_TOL: f64 = 1e-9;

/// Cached patterns of one formulation (SOCP or LP).
#[derive(Default)]
struct PatternCache {
    entries: Vec<Pattern>,
}

impl PatternCache {
    /// Index of the pattern for `mask`, made by `build` (evicting the least recently used
    /// beyond `cap` patterns) on a miss.
    fn lookup(
        &mut self,
        mask: &[u64],
        cap: usize,
        clock: u64,
        stats: &mut RoutingStats,
        build: impl FnOnce() -> Pattern,
    ) -> usize {
        let idx = match self.entries.iter().position(|p| p.mask == mask) {
            Some(idx) => idx,
            None => {
                stats.pattern_builds += 1;
                let pat = build();
                if self.entries.len() < cap {
                    self.entries.push(pat);
                    self.entries.len() - 1
                } else {
                    let (lru, _) = self
                        .entries
                        .iter()
                        .enumerate()
                        .min_by_key(|(_, p)| p.last_used)
                        .expect("max_patterns ≥ 1");
                    self.entries[lru] = pat;
                    lru
                }
            }
        };
        self.entries[idx].last_used = clock;
        idx
    }
}

/// A reusable workspace for eq. (5) at a fixed N.
pub struct RoutingProblem {
    n_robots: usize,
    settings: RoutingSettings,
    clarabel: DefaultSettings<f64>,
    socp: PatternCache,
    lp: PatternCache,
    /// Joint (two-configuration) SOCP patterns of [`RoutingProblem::solve_pair_into`].
    joint: PatternCache,
    mask: Vec<u64>,
    rhat: DMatrix<f64>,
    tree: TreeScratch,
    clock: u64,
    stats: RoutingStats,
    certificates: Certificates,
    /// Column generation: the working set, the links a round adds, the support of the last
    /// solve's α, the duals, and scratch.
    work: Vec<u64>,
    added: Vec<u64>,
    support: Vec<u64>,
    duals: Duals,
    scratch: Vec<(f64, usize)>,
    /// Whether `duals` holds the duals of an earlier column-generation solve.
    have_duals: bool,
    /// The interior-point method's buffers.
    ipm: InteriorPoint,
}

impl RoutingProblem {
    /// Builds the workspace for N robots.
    pub fn new(n_robots: usize, settings: RoutingSettings) -> Self {
        let n1 = n_robots + 1;
        let clarabel = clarabel_settings(&settings);
        Self {
            n_robots,
            settings,
            clarabel,
            socp: PatternCache::default(),
            lp: PatternCache::default(),
            joint: PatternCache::default(),
            mask: vec![0; mask_words(n1)],
            rhat: DMatrix::zeros(n1, n1),
            tree: TreeScratch::default(),
            clock: 0,
            stats: RoutingStats::default(),
            certificates: Certificates::new(n1),
            work: vec![0; mask_words(n1)],
            added: vec![0; mask_words(n1)],
            support: vec![0; mask_words(n1)],
            duals: Duals::zeros(n1),
            scratch: Vec::new(),
            have_duals: false,
            ipm: InteriorPoint::default(),
        }
    }

    /// N, the number of robots.
    pub fn n_robots(&self) -> usize {
        self.n_robots
    }

    /// The settings.
    pub fn settings(&self) -> &RoutingSettings {
        &self.settings
    }

    /// Changes the pruning threshold (cached patterns stay valid: they are keyed by the
    /// kept link set).
    pub fn set_r_min(&mut self, r_min: f64) {
        self.settings.r_min = r_min;
    }

    /// Counters since construction.
    pub fn stats(&self) -> RoutingStats {
        self.stats
    }

    /// True when a kept dual certificate proves that eq. (5) (the robust SOCP) has no
    /// solution with a_Δ ≥ 0 for these rates: its bound B < 0 (see `dual.rs`). Then
    /// the α any method returns has a negative margin, so a caller that only asks
    /// whether a_Δ ≥ 0 can skip the solve. Certificates come from earlier robust solves
    /// of this workspace whose optimum was negative, and from decisions that stopped
    /// below 0; at most [`RoutingSettings::certificates`] are kept, the oldest replaced
    /// first. Costs N² square roots once, then O(N²) multiply-adds per certificate,
    /// newest first, against 60 µs for a solve at N = 5.
    pub fn proves_infeasible(
        &mut self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
    ) -> bool {
        self.stats.screens += 1;
        let kappa = norm_ppf(eps);
        let r_min = self.settings.r_min;
        let certs = &mut self.certificates;
        if certs.kept.is_empty() {
            return false;
        }
        // κ√R̃ once for every certificate.
        certs.deviations.resize_mut(rvar.nrows(), rvar.ncols(), 0.0);
        for (d, &v) in certs.deviations.iter_mut().zip(rvar.iter()) {
            *d = kappa * v.sqrt();
        }
        // Newest first: the configuration is most likely near the last one proven. A
        // margin below zero by more than rounding, so a numerically zero optimum is never
        // screened out.
        let (newer, older) = certs.kept.split_at(certs.next.min(certs.kept.len()));
        let proven = newer.iter().rev().chain(older.iter().rev()).any(|c| {
            c.bound_with_deviations(rbar, &certs.deviations, a_min, r_min) < -CERTIFICATE_TOL
        });
        if proven {
            self.stats.screened += 1;
        }
        proven
    }

    /// Solves eq. (5) for rates (R̄, R̃), requirements a_min (len N+1) and ε, with the
    /// method of [`RoutingSettings::method`].
    pub fn solve(
        &mut self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
    ) -> Result<RoutingSolution, RoutingError> {
        self.solve_with(self.settings.method, rbar, rvar, a_min, eps)
    }

    /// Like [`solve`](Self::solve) with an explicit method.
    pub fn solve_with(
        &mut self,
        method: RoutingMethod,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
    ) -> Result<RoutingSolution, RoutingError> {
        let mut out = RoutingSolution::empty(self.n_robots);
        self.solve_into(method, rbar, rvar, a_min, eps, &mut out)?;
        Ok(out)
    }

    /// Like [`solve_with`](Self::solve_with), writing into `out` (α resized if needed), so
    /// that a hot loop allocates nothing once the pattern of its masks is cached.
    pub fn solve_into(
        &mut self,
        method: RoutingMethod,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        self.solve_to(SolveTo::Optimum, method, rbar, rvar, a_min, eps, out)
    }

    /// Like [`solve_into`](Self::solve_into) for a caller that asks only whether
    /// a_Δ* ≥ `threshold`: the robust SOCP's interior-point solve may stop as soon as the
    /// dual bound of one of its iterates proves a_Δ* < `threshold`, with status
    /// [`RoutingStatus::Below`], α = 0 and that bound as `out.a_delta`. Otherwise the
    /// result is [`solve_into`]'s exactly, so `out.a_delta ≥ threshold` (or `>`) is the
    /// same test either way.
    ///
    /// [`solve_into`]: Self::solve_into
    #[allow(clippy::too_many_arguments)]
    pub fn decide_into(
        &mut self,
        method: RoutingMethod,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
        threshold: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        let to = SolveTo::Above(threshold);
        self.solve_to(to, method, rbar, rvar, a_min, eps, out)
    }

    /// [`solve_into`](Self::solve_into) or [`decide_into`](Self::decide_into), as `to`
    /// says.
    #[allow(clippy::too_many_arguments)]
    fn solve_to(
        &mut self,
        to: SolveTo,
        method: RoutingMethod,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        self.settings.validate()?;
        validate_input(self.n_robots, rbar, rvar, a_min, eps)?;
        let n1 = self.n_robots + 1;
        if out.alpha.shape() != (n1, n1) {
            out.alpha = DMatrix::zeros(n1, n1);
        }
        let kappa = norm_ppf(eps);
        let k = self.settings.discount_k.unwrap_or(kappa);
        self.begin_solve();
        out.status = match method {
            RoutingMethod::SingleRoute => {
                single_route_alpha(
                    rbar,
                    rvar,
                    a_min,
                    k,
                    self.settings.r_min,
                    &mut self.tree,
                    &mut out.alpha,
                );
                RoutingStatus::Optimal
            }
            RoutingMethod::Robust => self.solve_conic(
                to,
                false,
                &[(rbar, rbar, rvar)],
                a_min,
                kappa,
                &mut out.alpha,
            ),
            RoutingMethod::Discounted => {
                for j in 0..n1 {
                    for i in 0..n1 {
                        self.rhat[(i, j)] = (rbar[(i, j)] - k * rvar[(i, j)].sqrt()).max(0.0);
                    }
                }
                let rhat = std::mem::replace(&mut self.rhat, DMatrix::zeros(0, 0));
                let status = self.solve_conic(
                    SolveTo::Optimum,
                    true,
                    &[(rbar, &rhat, rvar)],
                    a_min,
                    kappa,
                    &mut out.alpha,
                );
                self.rhat = rhat;
                status
            }
        };
        out.a_delta = if out.status == RoutingStatus::Below {
            self.stats.last_bound
        } else {
            robust_margin(&out.alpha, rbar, rvar, self.settings.variance, a_min, kappa)
        };
        Ok(())
    }

    /// Counts a solve and clears the last solve's figures.
    fn begin_solve(&mut self) {
        self.clock += 1;
        self.stats.solves += 1;
        self.stats.last_iterations = 0;
        self.stats.last_solver_a_delta = f64::NAN;
        self.stats.last_setup_secs = 0.0;
        self.stats.last_iterate_secs = 0.0;
        self.stats.last_rounds = 0;
        self.stats.last_links = 0;
        self.stats.last_bound = f64::NAN;
    }

    /// Solves eq. (5) *jointly* at two configurations: one α and one a_Δ with every
    /// robot's chance constraint holding at both, i.e. the α with the largest smaller
    /// margin `min(a_Δ at A, a_Δ at B)`. The SOCP has both configurations' cone blocks over
    /// the same variables (about twice the rows of one solve). EXTEND uses it where the α
    /// re-solved at one state does not hold one step back (a handover). `out.a_delta` is
    /// the smaller robust margin of the returned α at the two. Always the robust method;
    /// no dual certificate is kept (its bound is for the joint problem).
    pub fn solve_pair_into(
        &mut self,
        a: (&DMatrix<f64>, &DMatrix<f64>),
        b: (&DMatrix<f64>, &DMatrix<f64>),
        a_min: &[f64],
        eps: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        self.pair_to(SolveTo::Optimum, a, b, a_min, eps, out)
    }

    /// [`solve_pair_into`](Self::solve_pair_into) for a caller that asks only whether the
    /// joint optimum reaches `threshold`, stopping as [`decide_into`](Self::decide_into)
    /// does.
    pub fn decide_pair_into(
        &mut self,
        a: (&DMatrix<f64>, &DMatrix<f64>),
        b: (&DMatrix<f64>, &DMatrix<f64>),
        a_min: &[f64],
        eps: f64,
        threshold: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        self.pair_to(SolveTo::Above(threshold), a, b, a_min, eps, out)
    }

    /// [`solve_pair_into`](Self::solve_pair_into) or
    /// [`decide_pair_into`](Self::decide_pair_into), as `to` says.
    fn pair_to(
        &mut self,
        to: SolveTo,
        (rbar_a, rvar_a): (&DMatrix<f64>, &DMatrix<f64>),
        (rbar_b, rvar_b): (&DMatrix<f64>, &DMatrix<f64>),
        a_min: &[f64],
        eps: f64,
        out: &mut RoutingSolution,
    ) -> Result<(), RoutingError> {
        self.settings.validate()?;
        validate_input(self.n_robots, rbar_a, rvar_a, a_min, eps)?;
        validate_input(self.n_robots, rbar_b, rvar_b, a_min, eps)?;
        let n1 = self.n_robots + 1;
        if out.alpha.shape() != (n1, n1) {
            out.alpha = DMatrix::zeros(n1, n1);
        }
        let kappa = norm_ppf(eps);
        self.begin_solve();
        self.stats.pair_solves += 1;
        out.status = self.solve_conic(
            to,
            false,
            &[(rbar_a, rbar_a, rvar_a), (rbar_b, rbar_b, rvar_b)],
            a_min,
            kappa,
            &mut out.alpha,
        );
        let v = self.settings.variance;
        out.a_delta = if out.status == RoutingStatus::Below {
            self.stats.last_bound
        } else {
            robust_margin(&out.alpha, rbar_a, rvar_a, v, a_min, kappa)
                .min(robust_margin(&out.alpha, rbar_b, rvar_b, v, a_min, kappa))
        };
        Ok(())
    }

    /// Solves the SOCP (or, with `lp`, the LP on the discounted rates) and writes the
    /// projected α. `states` holds per configuration (R̄ for pruning, the rates the
    /// constraints use, R̃); two configurations make the joint problem of
    /// [`solve_pair_into`](Self::solve_pair_into). The steps: prune the links into a mask,
    /// take the mask's cached pattern, write the rates into it, update (or build) its
    /// solver, solve, keep a dual certificate of an infeasible optimum, and read α back;
    /// with [`Columns::Generated`] (the robust SOCP at one configuration) the same on each
    /// working set of the column-generation loop. `to` is honoured by the dense solves
    /// (one configuration or two), not by column generation.
    fn solve_conic(
        &mut self,
        to: SolveTo,
        lp: bool,
        states: &[(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>)],
        a_min: &[f64],
        kappa: f64,
        alpha: &mut DMatrix<f64>,
    ) -> RoutingStatus {
        let t0 = Instant::now();
        alpha.fill(0.0);
        let status = if !self.prune(lp, states) {
            // No link survives pruning: α = 0 is the only routing.
            RoutingStatus::Optimal
        } else if let [(_, rates, rvar)] = states
            && !lp
            && self.settings.columns == Columns::Generated
            && self.n_robots >= self.settings.columns_min_robots
        {
            self.solve_columns(rates, rvar, a_min, kappa, alpha)
        } else {
            self.solve_dense(to, lp, states, a_min, kappa, alpha)
        };
        self.stats.last_setup_secs =
            (t0.elapsed().as_secs_f64() - self.stats.last_iterate_secs).max(0.0);
        status
    }

    /// One solve over every link of `mask`; keeps a dual certificate of an infeasible
    /// optimum, or of the iterate a decision stopped at below 0.
    fn solve_dense(
        &mut self,
        to: SolveTo,
        lp: bool,
        states: &[(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>)],
        a_min: &[f64],
        kappa: f64,
        alpha: &mut DMatrix<f64>,
    ) -> RoutingStatus {
        let idx = match self.solve_pattern(to, lp, false, states, a_min, kappa) {
            Some(Solved::At(idx)) => idx,
            Some(Solved::Below { certificate }) => {
                if certificate && self.settings.certificates > 0 {
                    self.certificates.keep_scratch(self.settings.certificates);
                }
                return RoutingStatus::Below;
            }
            None => return RoutingStatus::SolverFailed,
        };
        let copies = states.len();
        let half_duplex = self.settings.half_duplex;
        let cache = if lp {
            &mut self.lp
        } else if copies > 1 {
            &mut self.joint
        } else {
            &mut self.socp
        };
        let pat = &cache.entries[idx];
        let Some(sol) = pat.solution() else {
            return RoutingStatus::SolverFailed;
        };
        // Only infeasible optima are kept: near a feasible one the bound is positive and
        // proves nothing.
        if !lp
            && self.settings.certificates > 0
            && matches!(
                sol.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            )
            && self.stats.last_solver_a_delta < 0.0
        {
            self.certificates
                .keep(pat, &sol.z, self.settings.certificates);
        }
        let status = routing_status(sol.status);
        if matches!(
            status,
            RoutingStatus::Optimal | RoutingStatus::AlmostOptimal | RoutingStatus::SolverFailed
        ) {
            read_alpha(alpha, &pat.links, &sol.x, half_duplex);
        }
        if !self.settings.reuse_solver {
            cache.entries[idx].solver = None;
        }
        status
    }

    /// Column generation over links (`columns.rs`): solves on the working set, prices
    /// every left-out link with the duals and adds those that can raise a_Δ, until none
    /// can or the certified bound meets a_Δ within the solver's tolerances. Past
    /// `columns_max_rounds`, or when a round fails, solves the dense problem instead.
    fn solve_columns(
        &mut self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        kappa: f64,
        alpha: &mut DMatrix<f64>,
    ) -> RoutingStatus {
        let states = [(rbar, rbar, rvar)];
        let s = &self.settings;
        let (half_duplex, reuse) = (s.half_duplex, s.reuse_solver);
        let (max_rounds, add_per_sender) = (s.columns_max_rounds, s.columns_add);
        let (tol_abs, tol_rel) = (s.tol_gap_abs, s.tol_gap_rel);
        let (columns_initial, slack) = (s.columns_initial, s.columns_slack);
        let variance = s.variance;
        let reciprocal = variance == Variance::Reciprocal;
        self.work.fill(0);
        best_links(
            rbar,
            &self.mask,
            columns_initial,
            &mut self.work,
            &mut self.scratch,
        );
        for ((w, &sup), &m) in self.work.iter_mut().zip(&self.support).zip(&self.mask) {
            *w |= sup & m;
        }
        if self.have_duals && slack > 0.0 {
            // The links that nearly price in at the last solve's duals (`columns.rs`).
            let unit = rbar.iter().copied().fold(0.0, f64::max);
            let pricing = Pricing {
                rbar,
                rvar,
                a_min,
                kappa,
                half_duplex,
                reciprocal,
                full: &self.mask,
                work: &self.work,
                tau: -slack * unit,
                add_per_sender: usize::MAX,
            };
            self.added.fill(0);
            pricing.run(&self.duals, &mut self.added, &mut self.scratch);
            for (w, &a) in self.work.iter_mut().zip(&self.added) {
                *w |= a;
            }
        }
        for _ in 0..max_rounds {
            self.stats.rounds += 1;
            let Some(Solved::At(idx)) =
                self.solve_pattern(SolveTo::Optimum, false, true, &states, a_min, kappa)
            else {
                break;
            };
            let pat = &self.socp.entries[idx];
            let Some(sol) = pat.solution() else {
                break;
            };
            let status = routing_status(sol.status);
            // A round that stopped short (iteration limit, insufficient progress) still
            // has a feasible α and a dual point (projected into the cone): it ends the
            // loop only if the certificate closes the gap, else the dense solve runs.
            let solved = matches!(
                status,
                RoutingStatus::Optimal | RoutingStatus::AlmostOptimal
            );
            if status == RoutingStatus::Infeasible || !pat.duals(&sol.z, pat.unit, &mut self.duals)
            {
                break;
            }
            alpha.fill(0.0);
            read_alpha(alpha, &pat.links, &sol.x, half_duplex);
            let infeasible = solved && self.stats.last_solver_a_delta < 0.0;
            if !reuse {
                self.socp.entries[idx].solver = None;
            }
            let unit = self.socp.entries[idx].unit;
            let a_delta = robust_margin(alpha, rbar, rvar, variance, a_min, kappa);
            let n = self.n_robots as f64;
            let pricing = Pricing {
                rbar,
                rvar,
                a_min,
                kappa,
                half_duplex,
                reciprocal,
                full: &self.mask,
                work: &self.work,
                tau: tol_abs * unit / n,
                add_per_sender,
            };
            self.added.fill(0);
            let (bound, added) = pricing.run(&self.duals, &mut self.added, &mut self.scratch);
            self.stats.last_bound = bound;
            let closed = bound - a_delta <= tol_abs * unit + tol_rel * a_delta.abs();
            if closed || (solved && added == 0) {
                if infeasible && self.settings.certificates > 0 {
                    self.certificates
                        .keep_duals(&self.duals, self.settings.certificates);
                }
                self.remember_support(alpha);
                self.have_duals = true;
                return if solved {
                    status
                } else {
                    RoutingStatus::AlmostOptimal
                };
            }
            if !solved || added == 0 {
                break;
            }
            for (w, &a) in self.work.iter_mut().zip(&self.added) {
                *w |= a;
            }
        }
        self.stats.dense_fallbacks += 1;
        self.stats.last_bound = f64::NAN;
        alpha.fill(0.0);
        let status = self.solve_dense(SolveTo::Optimum, false, &states, a_min, kappa, alpha);
        self.remember_support(alpha);
        status
    }

    /// Keeps the links that carry flow in `alpha` for the next working set.
    fn remember_support(&mut self, alpha: &DMatrix<f64>) {
        let n1 = self.n_robots + 1;
        self.support.fill(0);
        for i in 1..n1 {
            for j in 0..n1 {
                if j != i && alpha[(i, j)] > SUPPORT_MIN {
                    set_bit(&mut self.support, link_bit(n1, i, j));
                }
            }
        }
    }

    /// Solves on the pattern of `mask` (or of the working set, with `working`): takes the
    /// mask's cached pattern (building it on a miss), writes the rates into it, updates
    /// (or builds) its solver and solves. Returns the pattern's index in its cache, or
    /// [`Solved::Below`] when a decision stopped at an iterate whose dual bound (in
    /// `stats.last_bound`) is below its threshold; None when Clarabel rejects the data.
    fn solve_pattern(
        &mut self,
        to: SolveTo,
        lp: bool,
        working: bool,
        states: &[(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>)],
        a_min: &[f64],
        kappa: f64,
    ) -> Option<Solved> {
        let n1 = self.n_robots + 1;
        let copies = states.len();
        let cache = if lp {
            &mut self.lp
        } else if copies > 1 {
            &mut self.joint
        } else {
            &mut self.socp
        };
        let mask = if working { &self.work } else { &self.mask };
        let half_duplex = self.settings.half_duplex;
        // The LP has no cone rows, so the variance form does not reach its structure.
        let reciprocal = !lp && self.settings.variance == Variance::Reciprocal;
        let idx = cache.lookup(
            mask,
            self.settings.max_patterns,
            self.clock,
            &mut self.stats,
            || Pattern::build(n1, mask, half_duplex, lp, copies, reciprocal),
        );
        let pat = &mut cache.entries[idx];
        let unit = match states {
            [(_, rates, rvar)] => pat.fill(rates, rvar, a_min, kappa),
            [(_, ra, va), (_, rb, vb)] => pat.fill_copies(&[(ra, va), (rb, vb)], a_min, kappa),
            _ => unreachable!("one or two configurations"),
        };
        let t1 = Instant::now();
        let newton = self.settings.newton(pat.links.len(), lp);
        let small = newton.is_some();
        // The LP's rows carry the discounted rates, not eq. (5)'s.
        let threshold = match to {
            SolveTo::Above(t) if !lp && self.settings.early_stop => t - CERTIFICATE_TOL,
            _ => f64::NEG_INFINITY,
        };
        let (outcome, bound) = newton.map_or((Outcome::Failed, f64::INFINITY), |newton| {
            solve_ipm(pat, &self.settings, newton, &mut self.ipm, threshold)
        });
        pat.ipm_solved = outcome == Outcome::Solved;
        self.stats.last_iterate_secs += t1.elapsed().as_secs_f64();
        if outcome == Outcome::Stopped {
            let iterations = pat.ipm_solution.as_ref().map_or(0, |s| s.iterations);
            self.stats.count_round(pat.links.len(), iterations);
            self.stats.last_bound = bound;
            self.stats.stopped += 1;
            // A stop below 0 of one configuration is a certificate for the screen.
            let z = self.ipm.dual();
            let certificate = copies == 1
                && bound < -CERTIFICATE_TOL
                && pat.dual_certificate(z, &mut self.certificates.scratch);
            return Some(Solved::Below { certificate });
        }
        if !pat.ipm_solved {
            if small {
                self.stats.ipm_fallbacks += 1;
            }
            if !prepare_solver(pat, &self.settings, &self.clarabel, &mut self.stats) {
                return None;
            }
            let solver = pat.solver.as_mut()?;
            let t1 = Instant::now();
            solver.solve();
            self.stats.last_iterate_secs += t1.elapsed().as_secs_f64();
        }
        let sol = pat.solution()?;
        self.stats.count_round(pat.links.len(), sol.iterations);
        self.stats.last_solver_a_delta = sol.x.last().map_or(f64::NAN, |x| x * unit);
        Some(Solved::At(idx))
    }

    /// Sets `mask` to the kept links: those with `R̄ ≥ r_min` in some configuration (and,
    /// in the LP, a positive discounted rate there). False when none is kept.
    fn prune(
        &mut self,
        lp: bool,
        states: &[(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>)],
    ) -> bool {
        let n1 = self.n_robots + 1;
        let r_min = self.settings.r_min;
        self.mask.fill(0);
        let mut any = false;
        for &(rbar, rates, _) in states {
            for i in 1..n1 {
                for j in 0..n1 {
                    if j != i && rbar[(i, j)] >= r_min && !(lp && rates[(i, j)] <= 0.0) {
                        set_bit(&mut self.mask, link_bit(n1, i, j));
                        any = true;
                    }
                }
            }
        }
        any
    }
}

/// Dual certificates of recent infeasible solves (a ring), and the scratch of the one in
/// progress.
struct Certificates {
    kept: Vec<DualCertificate>,
    next: usize,
    scratch: DualCertificate,
    /// κ√R̃ of the configuration being screened.
    deviations: DMatrix<f64>,
}

impl Certificates {
    fn new(n1: usize) -> Self {
        Self {
            kept: Vec::new(),
            next: 0,
            scratch: DualCertificate::zeros(n1),
            deviations: DMatrix::zeros(n1, n1),
        }
    }

    /// Keeps the certificate of a solve on `pat` with dual `z`, when z gives one,
    /// replacing the oldest once `cap` are kept.
    fn keep(&mut self, pat: &Pattern, z: &[f64], cap: usize) {
        if pat.dual_certificate(z, &mut self.scratch) {
            self.keep_scratch(cap);
        }
    }

    /// Keeps the certificate of the duals of a column-generation solve (λ, and m zero off
    /// the working set: a point of the full problem's dual cone).
    fn keep_duals(&mut self, duals: &Duals, cap: usize) {
        self.scratch.lambda.copy_from_slice(&duals.lambda);
        self.scratch.m.copy_from(&duals.m);
        self.keep_scratch(cap);
    }

    /// Keeps the certificate in the scratch, replacing the oldest once `cap` are kept.
    fn keep_scratch(&mut self, cap: usize) {
        let cert = &self.scratch;
        if self.kept.len() < cap {
            self.kept.push(cert.clone());
        } else {
            let k = self.next % self.kept.len();
            let slot = &mut self.kept[k];
            slot.lambda.copy_from_slice(&cert.lambda);
            slot.m.copy_from(&cert.m);
        }
        self.next = (self.next + 1) % cap;
    }
}

/// Readies `pat`'s solver for its current values: updates the solver built on it (with
/// solver reuse on) or builds a new one. False when Clarabel rejects the data.
fn prepare_solver(
    pat: &mut Pattern,
    settings: &RoutingSettings,
    clarabel: &DefaultSettings<f64>,
    stats: &mut RoutingStats,
) -> bool {
    if settings.reuse_solver
        && let Some(solver) = pat.solver.as_mut()
        && update_solver(
            solver,
            &pat.a.nzval,
            &pat.b,
            &pat.q,
            clarabel,
            settings.equilibrate && settings.reequilibrate,
        )
    {
        return true;
    }
    match DefaultSolver::new(&pat.p, &pat.q, &pat.a, &pat.b, &pat.cones, clarabel.clone()) {
        Ok(s) => {
            stats.solver_builds += 1;
            pat.solver = Some(s);
            true
        }
        Err(_) => {
            // Our structure is built consistently; a rejection is a solver failure.
            pat.solver = None;
            false
        }
    }
}

/// Solves `pat`'s current values with relaynet's interior-point method into
/// `pat.ipm_solution`, stopping at the first iterate whose dual bound
/// ([`Pattern::bound`]) is below `threshold` (−∞: never). Returns how the solve ended and,
/// after a stop, that bound.
fn solve_ipm(
    pat: &mut Pattern,
    settings: &RoutingSettings,
    newton: Newton,
    ipm: &mut InteriorPoint,
    threshold: f64,
) -> (Outcome, f64) {
    let tol = IpmSettings {
        gap_abs: settings.tol_gap_abs,
        gap_rel: settings.tol_gap_rel,
        feas: settings.tol_feas,
        max_iter: settings.max_iter,
        newton,
    };
    // The solution is taken out while the stop test reads the pattern.
    let (m, n) = (pat.a.m, pat.a.n);
    let mut out = (pat.ipm_solution.take()).unwrap_or_else(|| DefaultSolution::new(n, m));
    let mut bound = f64::INFINITY;
    let read = &*pat;
    let mut below = |z: &[f64]| {
        threshold > f64::NEG_INFINITY && {
            bound = read.bound(z);
            bound < threshold
        }
    };
    let outcome = ipm.solve(
        &read.a,
        &read.b,
        &read.q,
        &read.cones,
        tol,
        &mut out,
        &mut below,
    );
    pat.ipm_solution = Some(out);
    (outcome, bound)
}

/// The routing status of a Clarabel status.
fn routing_status(status: SolverStatus) -> RoutingStatus {
    match status {
        SolverStatus::Solved => RoutingStatus::Optimal,
        SolverStatus::AlmostSolved => RoutingStatus::AlmostOptimal,
        SolverStatus::PrimalInfeasible
        | SolverStatus::DualInfeasible
        | SolverStatus::AlmostPrimalInfeasible
        | SolverStatus::AlmostDualInfeasible => RoutingStatus::Infeasible,
        _ => RoutingStatus::SolverFailed,
    }
}

/// Writes the solver's link values `x` (non-finite as 0, negative as 0) into α and
/// projects it onto the time budgets.
fn read_alpha(alpha: &mut DMatrix<f64>, links: &[(usize, usize)], x: &[f64], half_duplex: bool) {
    for (&(i, j), &x) in links.iter().zip(x) {
        alpha[(i, j)] = if x.is_finite() { x.max(0.0) } else { 0.0 };
    }
    project_budgets(alpha, half_duplex);
}

/// Loads the pattern's current values into a solver built on the same pattern, keeping its
/// KKT ordering and symbolic factorisation. With `reequilibrate`, the Ruiz equilibration
/// is recomputed from the new values exactly as `DefaultSolver::new` does, so the
/// iterations are those of a fresh solver; without it Clarabel reapplies the scaling of
/// the values it was built with, which can cost iterations when the rates have moved.
fn update_solver(
    solver: &mut DefaultSolver<f64>,
    a_nzval: &Vec<f64>,
    b: &Vec<f64>,
    q: &Vec<f64>,
    settings: &DefaultSettings<f64>,
    reequilibrate: bool,
) -> bool {
    if reequilibrate {
        let eq = &mut solver.data.equilibration;
        eq.d.fill(1.0);
        eq.dinv.fill(1.0);
        eq.e.fill(1.0);
        eq.einv.fill(1.0);
        eq.c = 1.0;
        solver.data.A.nzval.copy_from_slice(a_nzval);
        solver.data.b.copy_from_slice(b);
        solver.data.q.copy_from_slice(q);
        solver.data.equilibrate(&solver.cones, settings);
    }
    // These reapply the (new) scaling to the raw values and refresh the KKT matrix.
    solver.update_A(a_nzval).is_ok() && solver.update_b(b).is_ok() && solver.update_q(q).is_ok()
}

/// Scales α down uniformly so that every time budget holds exactly (the interior-point
/// solution can exceed 1 by the solver tolerance).
fn project_budgets(alpha: &mut DMatrix<f64>, half_duplex: bool) {
    let n1 = alpha.nrows();
    let mut worst: f64 = 1.0;
    for i in 1..n1 {
        let mut used = 0.0;
        for j in 0..n1 {
            if j != i {
                used += alpha[(i, j)];
                if half_duplex && j >= 1 {
                    used += alpha[(j, i)];
                }
            }
        }
        worst = worst.max(used);
    }
    if worst > 1.0 {
        alpha.scale_mut(1.0 / worst);
    }
}

fn clarabel_settings(s: &RoutingSettings) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        max_iter: s.max_iter,
        tol_gap_abs: s.tol_gap_abs,
        tol_gap_rel: s.tol_gap_rel,
        tol_feas: s.tol_feas,
        // Presolve and zero-dropping would change the structure and forbid value updates.
        presolve_enable: false,
        input_sparse_dropzeros: false,
        equilibrate_enable: s.equilibrate,
        iterative_refinement_enable: s.iterative_refinement,
        ..DefaultSettings::default()
    }
}

/// Checks sizes, ε and the entries that the formulation reads (rows 1..N, off-diagonal).
fn validate_input(
    n_robots: usize,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    a_min: &[f64],
    eps: f64,
) -> Result<(), RoutingError> {
    if n_robots == 0 {
        return Err(RoutingError::NoRobots);
    }
    let n1 = n_robots + 1;
    for (what, m) in [("rbar", rbar), ("rvar", rvar)] {
        if m.shape() != (n1, n1) {
            return Err(RoutingError::Size {
                what,
                found: format!("{}x{}", m.nrows(), m.ncols()),
                expected: format!("{n1}x{n1}"),
                n_robots,
            });
        }
    }
    if a_min.len() != n1 {
        return Err(RoutingError::Size {
            what: "a_min",
            found: format!("of length {}", a_min.len()),
            expected: format!("length {n1}"),
            n_robots,
        });
    }
    if !(eps > 0.5 && eps < 1.0) {
        return Err(RoutingError::Eps(eps));
    }
    for i in 1..n1 {
        for j in 0..n1 {
            if j == i {
                continue;
            }
            for (what, m) in [("rbar", rbar), ("rvar", rvar)] {
                let value = m[(i, j)];
                if !value.is_finite() {
                    return Err(RoutingError::NotFinite { what, i, j, value });
                }
                if value < 0.0 {
                    return Err(RoutingError::Negative { what, i, j, value });
                }
            }
        }
        if !a_min[i].is_finite() {
            return Err(RoutingError::NotFinite {
                what: "a_min",
                i,
                j: 0,
                value: a_min[i],
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod columns_tests;

#[cfg(test)]
mod variance_tests;

#[cfg(test)]
mod ipm_tests;
