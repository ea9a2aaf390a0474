//! Dual certificates of eq. (5): a cheap upper bound on a_Δ* at a new configuration from
//! the dual solution of a solve at another one.
//!
//! # Model
//! Take any multipliers λ_i ≥ 0 with Σ_i λ_i = 1 and, per robot, a vector μ_i over the
//! links touching i with ‖μ_i‖₂ ≤ λ_i (a point of the dual second-order cone). For every
//! feasible (α, a_Δ) of eq. (5) each cone gives
//! `λ_i (ā_i − a_i,min − a_Δ) + μ_i · (κ√R̃_e α_e)_e ≥ 0`, and summing over i (Σλ_i = 1
//! removes a_Δ's coefficient):
//!
//! ```text
//! a_Δ ≤ −Σ_i λ_i a_i,min + Σ_e c_e α_e,
//! c_ij = λ_i R̄_ij − λ_j R̄_ij [j ≥ 1] + κ √R̃_ij (μ_i,ij + μ_j,ij).
//! ```
//!
//! Maximising the right-hand side over the budget polytope `Σ_j α_ij ≤ 1, α ≥ 0` (it
//! separates by sender) gives the bound
//!
//! ```text
//! B(λ, μ; R̄, R̃) = −Σ_i λ_i a_i,min + Σ_i max(0, max_j c_ij)  ≥  a_Δ*,
//! ```
//!
//! valid for *any* rates, while (λ, μ) stay fixed. At the configuration where (λ, μ) are
//! Clarabel's optimal duals it equals a_Δ* up to the solver's tolerance (strong duality;
//! keeping the budgets as a polytope is at least as tight as dualising them). Rates move
//! continuously between line-of-sight changes, so near a configuration that was proven
//! infeasible (a_Δ* < 0) the same certificate often still gives B < 0, and the solve can
//! be skipped: the α it would return has margin ≤ a_Δ* ≤ B < 0, so the planner's
//! decision is the same. The half-duplex budget is a subset of the full-duplex one, so the
//! bound holds there as well.
//!
//! With the reciprocal variance the deviation entry of a robot pair is
//! `κ(√R̃_ij α_ij − √R̃_ji α_ji)` in both robots' cones, so with μ_i,{ij} its multiplier
//! in robot i's cone the same bound holds with `m_ij = μ_i,{ij} + μ_j,{ij}` and
//! `m_ji = −m_ij` (i < j) in place of `μ_i,ij + μ_j,ij` (`Pattern::dual_certificate`).

use nalgebra::DMatrix;

/// (λ, μ) of one solve, in the problem's own units: λ normalised to Σλ = 1, and per link
/// the summed deviation multiplier `m_ij = μ_i,ij + μ_j,ij`.
#[derive(Clone, Debug)]
pub struct DualCertificate {
    /// λ_i per node (λ_0 = 0: the sink has no constraint).
    pub(crate) lambda: Vec<f64>,
    /// m_ij per link i → j (zero for links the solve had pruned, unless the reciprocal
    /// variance's pair rows give them one).
    pub(crate) m: DMatrix<f64>,
}

impl DualCertificate {
    /// An all-zero certificate for N+1 = `n1` nodes, to be filled from a solve.
    pub(crate) fn zeros(n1: usize) -> Self {
        Self {
            lambda: vec![0.0; n1],
            m: DMatrix::zeros(n1, n1),
        }
    }

    /// B(λ, μ; R̄, R̃): an upper bound on the optimal a_Δ of eq. (5) for rates (R̄, R̃),
    /// requirements `a_min` and κ, over the links with `R̄ ≥ r_min` (the links the solve
    /// would keep).
    pub fn bound(
        &self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        kappa: f64,
        r_min: f64,
    ) -> f64 {
        self.bound_by(rbar, a_min, r_min, |i, j| kappa * rvar[(i, j)].sqrt())
    }

    /// [`bound`](Self::bound) with the deviations `κ√R̃_ij` given as a matrix, for a
    /// screen that tests many certificates at one configuration.
    pub fn bound_with_deviations(
        &self,
        rbar: &DMatrix<f64>,
        deviations: &DMatrix<f64>,
        a_min: &[f64],
        r_min: f64,
    ) -> f64 {
        self.bound_by(rbar, a_min, r_min, |i, j| deviations[(i, j)])
    }

    /// The bound with `deviation(i, j)` = κ√R̃_ij.
    #[inline]
    fn bound_by(
        &self,
        rbar: &DMatrix<f64>,
        a_min: &[f64],
        r_min: f64,
        deviation: impl Fn(usize, usize) -> f64,
    ) -> f64 {
        let n1 = self.lambda.len();
        let mut b = 0.0;
        for i in 1..n1 {
            let li = self.lambda[i];
            b -= li * a_min[i];
            let mut best = 0.0_f64;
            for j in 0..n1 {
                let r = rbar[(i, j)];
                if j == i || r < r_min {
                    continue;
                }
                let mut c = (li - self.lambda[j]) * r;
                let m = self.m[(i, j)];
                if m != 0.0 {
                    c += deviation(i, j) * m;
                }
                best = best.max(c);
            }
            b += best;
        }
        b
    }
}
