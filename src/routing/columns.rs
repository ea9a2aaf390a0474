//! Column generation over links for eq. (5): the SOCP solved on a small working set W of
//! links, with the dual solution pricing every left-out link, until no link can raise a_Δ.
//! The answer is the optimum of the full problem (every link with `R̄_ij ≥ r_min`) within
//! the solver's tolerance, and comes with a certificate: an upper bound on that optimum
//! computed from the duals over *all* links.
//!
//! # Pricing, from the dual of eq. (5)
//! Write the full problem over the links e = (i, j) that survive pruning (the notation of
//! the parent module): maximise a_Δ over α ≥ 0 subject to, for every robot i,
//!
//! ```text
//! (ā_i − a_i,min − a_Δ,  (κ√R̃_e α_e)_{e ∋ i}) ∈ Q      (cone, multipliers (λ_i, μ_i))
//! Σ_j α_ij (+ Σ_j α_ji with half duplex) ≤ 1          (budget, multiplier ν_i ≥ 0)
//! ```
//!
//! with `ā_i = Σ_j α_ij R̄_ij − Σ_{j≥1} α_ji R̄_ji`, `κ = Φ⁻¹(ε)`. Take any λ_i ≥ 0 with
//! Σ_i λ_i = 1, any μ_i with ‖μ_i‖₂ ≤ λ_i (a point of the dual cone, which is Q again) and
//! any ν ≥ 0. Pairing each cone with its multiplier and summing over robots, then adding the
//! budgets with ν (the Lagrangian), gives for every feasible (α, a_Δ)
//!
//! ```text
//! a_Δ ≤ −Σ_i λ_i a_i,min + Σ_i ν_i + Σ_e d_e α_e,
//! c_ij = (λ_i − λ_j [j ≥ 1]) R̄_ij + κ√R̃_ij (μ_i,ij + μ_j,ij),
//! d_ij = c_ij − ν_i − ν_j [j ≥ 1, half duplex],
//! ```
//!
//! so the dual problem is: minimise `D = −Σ_i λ_i a_i,min + Σ_i ν_i` subject to
//! `d_e ≤ 0` for every link e (d_e is the reduced cost of the column α_e). Clarabel's
//! solution of the problem restricted to W gives an optimal (λ, μ, ν) of the *restricted*
//! dual (`Pattern::duals` reads it from the dual vector z: the cone rows give λ and μ,
//! the budget rows ν). A left-out link has no coordinate in the cones, so extend μ by
//! μ_i,e = μ_j,e = 0: the extended μ_i has the same norm, the point stays in the dual cone,
//! and for a left-out link
//!
//! ```text
//! d_ij = (λ_i − λ_j [j ≥ 1]) R̄_ij − ν_i − ν_j [j ≥ 1, half duplex]
//! ```
//!
//! (R̃_ij drops out: at α_ij = 0 the standard deviation √ã_i has zero slope in α_ij).
//! If every left-out link has d_e ≤ 0, the extended point is feasible for the full dual
//! with the restricted dual's objective D_W, so the full optimum is at most D_W, which
//! equals the restricted optimum (strong duality); as the restricted α is feasible for
//! the full problem, it is optimal there. A left-out link with d_e > 0 can raise a_Δ
//! (it violates the full dual's constraint); it joins W and the loop repeats. W only
//! grows, so the loop ends after at most one round per link; [`RoutingSettings::
//! columns_max_rounds`] bounds it, and the dense problem is solved past the bound.
//!
//! With the reciprocal variance (`RoutingSettings::variance`) the deviation coordinate
//! of robot i's cone for a pair {i, j} is `κ(√R̃_ij α_ij − √R̃_ji α_ji)`, shared by both
//! directions, so `μ_i,ij + μ_j,ij` above becomes `m_ij = ±(μ_i,{ij} + μ_j,{ij})`
//! (+ for i < j, − for i > j, the rows' orientation). A left-out link whose reverse is
//! in W has its pair's coordinates in the restricted cones already: its reduced cost
//! keeps the term `κ√R̃_ij m_ij` (routing back over a pair lowers the variance of the
//! flow the other way, so √ã_i has a negative slope there). Only links whose pair has
//! no link in W have R̃ drop out. The loop, the bound and the stopping rule are
//! otherwise the same.
//!
//! # The certificate
//! For any (λ, μ, ν) as above, maximising the Lagrangian's right-hand side over the
//! budgets gives an upper bound on the full optimum a_Δ* that needs no assumption on W:
//!
//! ```text
//! full duplex:  B = −Σ_i λ_i a_i,min + Σ_i max(0, max_j c_ij)
//! half duplex:  B = −Σ_i λ_i a_i,min + Σ_i ν_i + Σ_i max(0, max_j d_ij)
//! ```
//!
//! (the full-duplex budgets separate by sender, so ν is not needed there; that B is the
//! one of `dual.rs`). Maxima run over every link that survives pruning. The returned α is
//! feasible for the full problem, so its robust margin a_Δ (what the solve reports) and B
//! bracket the optimum: `a_Δ ≤ a_Δ* ≤ B`. The loop stops once no left-out link has
//! `d_e > τ`, or once `B − a_Δ ≤ tol_gap_abs·u + tol_gap_rel·|a_Δ|` (u: the rate unit of
//! the cone rows, the largest kept R̄), that is within the solver's own tolerances. The
//! threshold `τ = tol_gap_abs·u / N` keeps the sum of the positive parts left out below
//! the absolute tolerance. [`RoutingStats::last_bound`](super::RoutingStats) reports B.
//!
//! # The working set
//! The first W holds, per robot, its [`RoutingSettings::columns_initial`] best out-links
//! by R̄; the links that carried flow (α_e > [`SUPPORT_MIN`]) in the workspace's last
//! column-generation solve; and the links whose reduced cost d_e at that solve's duals,
//! evaluated at the new rates, is above `−columns_slack · u` (default 1e-3 of the largest
//! R̄). Along a motion these are mostly the links of the new optimum, so that one round
//! often suffices. Each round adds, per sender, at most [`RoutingSettings::columns_add`]
//! of its links with `d_e > τ`, the largest first. Every W is a pruning mask like any
//! other, so its pattern and Clarabel solver are cached as the dense ones are. Teams of
//! fewer than [`RoutingSettings::columns_min_robots`] robots are solved dense.
//!
//! # What it buys
//! The robust optimum spreads traffic: splitting a robot's flow over k links divides its
//! variance term by up to k, so on dense chains (every pair in line of sight) the optimum
//! uses about a third of the links (about 340 of 1024 at N = 32 with α > 1e-4), and the
//! working set at the optimum is larger still. Interior-point iterations cost less on a
//! smaller link set, but not in proportion, as the robots' coupling rows stay. The
//! figures are in `docs/routing.md` (`scripts/compare_solvers.py --layout chain`,
//! `cargo bench --bench routing -- routing_chain`).
//!
//! [`RoutingSettings::columns_max_rounds`]: super::RoutingSettings::columns_max_rounds
//! [`RoutingSettings::columns_initial`]: super::RoutingSettings::columns_initial
//! [`RoutingSettings::columns_add`]: super::RoutingSettings::columns_add
//! [`RoutingSettings::columns_min_robots`]: super::RoutingSettings::columns_min_robots

use nalgebra::DMatrix;

use super::pattern::{Duals, bit, link_bit, set_bit};

/// A link carried flow in a solve when its α exceeds this; such links start the next
/// column-generation solve's working set.
pub const SUPPORT_MIN: f64 = 1e-6;

/// The problem a round prices against.
pub(crate) struct Pricing<'a> {
    pub rbar: &'a DMatrix<f64>,
    pub rvar: &'a DMatrix<f64>,
    pub a_min: &'a [f64],
    pub kappa: f64,
    pub half_duplex: bool,
    /// The reciprocal variance: a left-out link whose reverse is in W has its pair's rows.
    pub reciprocal: bool,
    /// The full problem's links (those that survive pruning).
    pub full: &'a [u64],
    /// The working set W.
    pub work: &'a [u64],
    /// Price-in threshold τ, in rate units.
    pub tau: f64,
    /// At most this many links enter W per sender and round.
    pub add_per_sender: usize,
}

impl Pricing<'_> {
    /// Prices every left-out link against `duals`: sets the bits of the links that enter W
    /// in `add` and returns (the bound B of the module doc, the number of links added).
    /// `best` is scratch.
    pub fn run(
        &self,
        duals: &Duals,
        add: &mut [u64],
        best: &mut Vec<(f64, usize)>,
    ) -> (f64, usize) {
        let n1 = duals.lambda.len();
        let (lambda, nu) = (&duals.lambda, &duals.nu);
        let mut bound = 0.0;
        let mut added = 0;
        for i in 1..n1 {
            let li = lambda[i];
            bound -= li * self.a_min[i];
            best.clear();
            // max over j of c_ij (full duplex) or d_ij (half duplex), and 0.
            let mut top = 0.0_f64;
            for j in 0..n1 {
                if j == i {
                    continue;
                }
                let k = link_bit(n1, i, j);
                if !bit(self.full, k) {
                    continue;
                }
                let lj = if j >= 1 { lambda[j] } else { 0.0 };
                let mut c = (li - lj) * self.rbar[(i, j)];
                let in_work = bit(self.work, k);
                let in_rows =
                    in_work || (self.reciprocal && j >= 1 && bit(self.work, link_bit(n1, j, i)));
                if in_rows {
                    let m = duals.m[(i, j)];
                    if m != 0.0 {
                        c += self.kappa * self.rvar[(i, j)].sqrt() * m;
                    }
                }
                let hd_nu = if self.half_duplex && j >= 1 {
                    nu[j]
                } else {
                    0.0
                };
                let d = c - nu[i] - hd_nu;
                top = top.max(if self.half_duplex { d } else { c });
                if !in_work && d > self.tau {
                    best.push((d, j));
                }
            }
            bound += top;
            if self.half_duplex {
                bound += nu[i];
            }
            if best.len() > self.add_per_sender {
                best.select_nth_unstable_by(self.add_per_sender - 1, |a, b| b.0.total_cmp(&a.0));
                best.truncate(self.add_per_sender);
            }
            for &(_, j) in best.iter() {
                set_bit(add, link_bit(n1, i, j));
                added += 1;
            }
        }
        (bound, added)
    }
}

/// Sets in `work` each robot's `k` best out-links of `full` by R̄ (ties by index).
pub(crate) fn best_links(
    rbar: &DMatrix<f64>,
    full: &[u64],
    k: usize,
    work: &mut [u64],
    scratch: &mut Vec<(f64, usize)>,
) {
    let n1 = rbar.nrows();
    for i in 1..n1 {
        scratch.clear();
        for j in 0..n1 {
            if j != i && bit(full, link_bit(n1, i, j)) {
                scratch.push((rbar[(i, j)], j));
            }
        }
        if scratch.len() > k {
            scratch.select_nth_unstable_by(k - 1, |a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            scratch.truncate(k);
        }
        for &(_, j) in scratch.iter() {
            set_bit(work, link_bit(n1, i, j));
        }
    }
}
