//! Robust routing (Sec. II-C, eq. 5).
//!
//! SKELETON: the routing helper owns this module and fills it in.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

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
}

/// The solution of eq. (5) for one configuration.
#[derive(Clone, Debug)]
pub struct RoutingSolution {
    /// Solver outcome.
    pub status: RoutingStatus,
    /// a_Δ*: the configuration is feasible iff ≥ 0.
    pub a_delta: f64,
    /// α ((N+1)×(N+1), row 0 zero, diagonal zero).
    pub alpha: DMatrix<f64>,
}

/// Bad routing input.
#[derive(Debug, thiserror::Error)]
pub enum RoutingError {
    /// Anything wrong with the input, with a message.
    #[error("{0}")]
    Input(String),
}

/// Solver settings of eq. (5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoutingSettings {
    /// Links with R̄ below this are pruned. Default 0.01.
    pub r_min: f64,
    /// Half-duplex variant: Σ_j α_ij + Σ_j α_ji ≤ 1. Default false.
    pub half_duplex: bool,
}

impl Default for RoutingSettings {
    fn default() -> Self {
        Self {
            r_min: 0.01,
            half_duplex: false,
        }
    }
}

/// A reusable workspace for eq. (5) at a fixed N.
pub struct RoutingProblem {
    n_robots: usize,
    settings: RoutingSettings,
}

impl RoutingProblem {
    /// Builds the workspace for N robots.
    pub fn new(n_robots: usize, settings: RoutingSettings) -> Self {
        Self { n_robots, settings }
    }
    /// Solves eq. (5) for rates (R̄, R̃), requirements a_min (len N+1) and ε.
    pub fn solve(
        &mut self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        eps: f64,
    ) -> Result<RoutingSolution, RoutingError> {
        let _ = (rbar, rvar, a_min, eps, self.n_robots, &self.settings);
        todo!("routing helper")
    }
}

/// Per-node P[a_i ≥ a_i,min] = Φ((ā_i − a_i,min)/√ã_i) for a fixed α (entry 0 is 1).
pub fn reliability(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    a_min: &[f64],
    out: &mut [f64],
) {
    let _ = (alpha, rbar, rvar, a_min, out);
    todo!("routing helper")
}

/// Per-node (ā_i, ã_i) of eq. (1) for a fixed α (entry 0 is 0).
pub fn end_to_end_moments(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    abar: &mut [f64],
    avar: &mut [f64],
) {
    let _ = (alpha, rbar, rvar, abar, avar);
    todo!("routing helper")
}
