//! A primal–dual interior-point method for the conic programs of eq. (5).
//!
//! # Model
//! The problem is the one `pattern.rs` builds for Clarabel, with P = 0:
//!
//! ```text
//! minimise qᵀx  subject to  A x + s = b,  s ∈ K = R₊^p × Q^{d_1} × … × Q^{d_k},
//! ```
//!
//! with its dual `maximise −bᵀz subject to Aᵀz + q = 0, z ∈ K` (K is self-dual). The
//! method is the primal–dual path-following one of CVXOPT's `coneqp` (Vandenberghe, *The
//! CVXOPT linear and quadratic cone program solvers*, 2010) from an infeasible start
//! `x = 0, s = z = e`, with Nesterov–Todd scaling and Mehrotra's predictor–corrector:
//!
//! - **Scaling.** Per cone a W with `W z = W⁻¹ s = λ`: `w_r = √(s_r/z_r)` on R₊, and on a
//!   second-order cone `W = η W̄`, `W̄ = [w̄₀ w̄₁ᵀ; w̄₁ I + w̄₁w̄₁ᵀ/(1 + w̄₀)]` with
//!   `η = (‖s‖_J/‖z‖_J)^½`, `w̄ = (s̄ + J z̄)/(2γ)`, `γ = ((1 + s̄ᵀz̄)/2)^½`,
//!   s̄ = s/‖s‖_J, z̄ = z/‖z‖_J, `‖u‖_J² = u₀² − ‖u₁‖²`, J = diag(1, −I).
//! - **Newton step.** With r_x = Aᵀz + q, r_z = A x + s − b and a right-hand side t in
//!   the scaled space (−λ for the predictor; `−λ + λ ⦸ (σμe − (W⁻¹Δs_a) ∘ (WΔz_a))` for
//!   the corrector, ∘ and ⦸ the Jordan product and its inverse), the step solves
//!   `H Δx = −r_x − Aᵀg` with `H = Aᵀ W⁻² A`, `g = W⁻¹(W⁻¹ r_z + t)`, then
//!   `Δz = W⁻² A Δx + g` and `Δs = W(t − W Δz)`. On a second-order cone
//!   `W⁻² = η⁻² (2 (Jw̄)(Jw̄)ᵀ − J)`, so each cone adds `η⁻² (2uuᵀ − A_kᵀ J A_k)` to H with
//!   `u = A_kᵀ J w̄`: sparse outer products over the few links the cone touches.
//! - **Newton solve** ([`Newton`]). Either a dense Cholesky factorisation of H, or
//!   conjugate gradients on H preconditioned by H split into a block diagonal over the
//!   links plus a term of rank about 3N (`ipm/lowrank.rs`), until a step changes Δx by
//!   less than 1e-10 of it (at most eight steps).
//! - **Stop.** Clarabel's rule with its tolerances: `‖r_z‖∞ < tol_feas·max(1, ‖b‖∞ +
//!   ‖x‖∞ + ‖s‖∞)`, `‖r_x‖∞ < tol_feas·max(1, ‖q‖∞ + ‖x‖∞ + ‖z‖∞)` and the gap
//!   `|qᵀx + bᵀz|` below `tol_gap_abs`, or below `tol_gap_rel` times the smaller objective
//!   (at least 1).
//! - **Early stop.** Before each step the caller may test the iterate's z and end the
//!   solve. The planner uses it where it asks only whether a_Δ* reaches a threshold:
//!   every interior z gives a dual bound (`dual.rs`, `Pattern::bound`), and once that is
//!   below the threshold the optimum is too, whatever the remaining iterations would find.
//!
//! # Why it exists (beyond the paper)
//! At the team sizes of the paper's Fig. 5 (N ≤ 8, at most 72 links) the planner spends
//! most of its time in eq. (5), and a Clarabel iteration there costs its general
//! machinery (a sparse LDLᵀ of a quasi-definite KKT matrix several times the size of x,
//! residual and cone bookkeeping) on a problem whose normal matrix H is at most 73 × 73.
//! A dense Cholesky of H is cheaper. Eq. (5) is strictly feasible (α small and a_Δ very
//! negative) and bounded (α ≤ 1), so the method needs no homogeneous embedding and no
//! infeasibility detection. [`InteriorPoint::solve`] returns false where it does not
//! converge (iteration limit, a pivot or scaling that leaves the cone's interior), and the
//! caller solves with Clarabel instead. The dense solve's cost grows as the cube of the
//! links, so it serves up to `RoutingSettings::dense_max_links` links (the planner's: 56);
//! the low-rank solve's grows as the cube of the robots, and it serves larger problems up
//! to `RoutingSettings::lowrank_max_links`. The dual z the method returns has Clarabel's
//! convention, so the certificates (`dual.rs`) and the column pricing (`columns.rs`) read
//! it unchanged.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolution, SolverStatus, SupportedConeT};

mod lowrank;

use lowrank::LowRank;

/// How the method solves its Newton systems `H Δx = r`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Newton {
    /// A dense Cholesky factorisation of H, O(n³).
    #[default]
    Dense,
    /// H as diagonal plus low rank (`lowrank.rs`), the preconditioner of conjugate
    /// gradients on H.
    LowRank,
}

/// Conjugate-gradient steps of a low-rank Newton solve at most, and the relative size of
/// a step that ends them.
const MAX_CG_STEPS: usize = 8;
const CG_STEP_TOL: f64 = 1e-10;

/// One cone of K: R₊ rows, or one second-order cone.
#[derive(Clone, Copy, Debug)]
enum Block {
    Nonneg { start: usize, len: usize },
    Soc { start: usize, dim: usize },
}

/// The stopping rule, the iteration limit and the Newton solve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct IpmSettings {
    pub gap_abs: f64,
    pub gap_rel: f64,
    pub feas: f64,
    pub max_iter: u32,
    pub newton: Newton,
}

/// Buffers of the method, reused across solves.
#[derive(Default)]
pub(crate) struct InteriorPoint {
    blocks: Vec<Block>,
    /// A by rows: row r's entries are `row_col/row_val[row_ptr[r]..row_ptr[r + 1]]`.
    row_ptr: Vec<usize>,
    row_col: Vec<usize>,
    row_val: Vec<f64>,
    /// Scratch of the transposition and of the cones' column sets.
    next_entry: Vec<usize>,
    seen: Vec<bool>,
    /// Per second-order cone, the columns its rows touch (`cone_cols[cone_ptr[k]..]`).
    cone_ptr: Vec<usize>,
    cone_cols: Vec<usize>,
    /// The Newton solve of the current problem.
    newton: Newton,
    /// H (n × n, row-major), then its Cholesky factor in place ([`Newton::Dense`]).
    h: Vec<f64>,
    lowrank: LowRank,
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    dx: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    rx: Vec<f64>,
    rz: Vec<f64>,
    /// Scaling: w_r on R₊ rows, w̄ on second-order cones; η per block (1 on R₊).
    w: Vec<f64>,
    eta: Vec<f64>,
    lam: Vec<f64>,
    t: Vec<f64>,
    m1: Vec<f64>,
    m2: Vec<f64>,
    n1: Vec<f64>,
    n2: Vec<f64>,
    cg: CgBuffers,
}

/// The conjugate-gradient method's vectors: r, z, p, q over x, and two over the rows.
#[derive(Default)]
struct CgBuffers {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    row_a: Vec<f64>,
    row_b: Vec<f64>,
}

impl CgBuffers {
    fn resize(&mut self, m: usize, n: usize) {
        for (v, len) in [
            (&mut self.r, n),
            (&mut self.z, n),
            (&mut self.p, n),
            (&mut self.q, n),
            (&mut self.row_a, m),
            (&mut self.row_b, m),
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
    }
}

/// H = Aᵀ W⁻² A as an operator.
struct Normal<'a> {
    rows: &'a Rows<'a>,
    blocks: &'a [Block],
    w: &'a [f64],
    eta: &'a [f64],
}

impl Normal<'_> {
    /// out = H v, with `row_a`, `row_b` as scratch over the rows.
    fn apply(&self, v: &[f64], out: &mut [f64], row_a: &mut [f64], row_b: &mut [f64]) {
        self.rows.product(v, row_a);
        apply_w(self.blocks, self.w, self.eta, row_a, row_b, true);
        apply_w(self.blocks, self.w, self.eta, row_b, row_a, true);
        out.fill(0.0);
        self.rows.sub_transposed(row_a, out);
        for o in out.iter_mut() {
            *o = -*o;
        }
    }

    /// Solves H x = b by conjugate gradients preconditioned with the low-rank solve,
    /// which is close to H⁻¹, so that a few iterations recover the accuracy its
    /// eliminations lose near convergence. Stops when a step changes x by less than
    /// [`CG_STEP_TOL`] of it, or after [`MAX_CG_STEPS`] steps.
    fn pcg(&self, lowrank: &mut LowRank, b: &[f64], x: &mut [f64], cg: &mut CgBuffers) {
        let CgBuffers {
            r,
            z,
            p,
            q,
            row_a,
            row_b,
        } = cg;
        x.copy_from_slice(b);
        lowrank.solve(x);
        self.apply(x, q, row_a, row_b);
        for ((r, b), q) in r.iter_mut().zip(b).zip(q.iter()) {
            *r = b - q;
        }
        z.copy_from_slice(r);
        lowrank.solve(z);
        p.copy_from_slice(z);
        let mut rz = dot(r, z);
        for _ in 0..MAX_CG_STEPS {
            self.apply(p, q, row_a, row_b);
            let pq = dot(p, q);
            if !(pq > 0.0 && rz.is_finite()) {
                return;
            }
            let alpha = rz / pq;
            axpy(alpha, p, x);
            axpy(-alpha, q, r);
            if alpha.abs() * inf_norm(p) <= CG_STEP_TOL * inf_norm(x) {
                return;
            }
            z.copy_from_slice(r);
            lowrank.solve(z);
            let rz_next = dot(r, z);
            let beta = rz_next / rz;
            rz = rz_next;
            for (p, z) in p.iter_mut().zip(z.iter()) {
                *p = z + beta * *p;
            }
        }
    }
}

/// How a solve of [`InteriorPoint`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// Converged: x, s, z, the status (`Solved`) and the iterations are written.
    Solved,
    /// The caller's test accepted an iterate's z; only the iterations are written.
    Stopped,
    /// Did not converge, or the cones are not R₊ and second-order ones; the output is
    /// unspecified.
    Failed,
}

impl InteriorPoint {
    /// Solves the problem into `out`. Before each step, `stop` sees the iterate's z (a
    /// point of the cone's interior, so of the dual cone: K is self-dual); when it returns
    /// true the solve ends there ([`Outcome::Stopped`]). That lets a caller that needs
    /// only a certificate, not the optimum, stop as soon as a dual point gives one.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        a: &CscMatrix<f64>,
        b: &[f64],
        q: &[f64],
        cones: &[SupportedConeT<f64>],
        tol: IpmSettings,
        out: &mut DefaultSolution<f64>,
        stop: &mut dyn FnMut(&[f64]) -> bool,
    ) -> Outcome {
        let (m, n) = (a.m, a.n);
        if !self.setup(a, q, cones, tol.newton) {
            return Outcome::Failed;
        }
        let degree = self.degree() as f64;
        let (norm_b, norm_q) = (inf_norm(b), inf_norm(q));
        self.x.clear();
        self.x.resize(n, 0.0);
        identity(&self.blocks, m, &mut self.s);
        identity(&self.blocks, m, &mut self.z);
        for iter in 0..tol.max_iter {
            self.residuals(a, b, q);
            let pcost = dot(q, &self.x);
            let dcost = -dot(b, &self.z);
            // Clarabel's residuals and gaps, so that both stop at the same accuracy.
            let (nx, ns, nz) = (inf_norm(&self.x), inf_norm(&self.s), inf_norm(&self.z));
            let res_primal = inf_norm(&self.rz) / (norm_b + nx + ns).max(1.0);
            let res_dual = inf_norm(&self.rx) / (norm_q + nx + nz).max(1.0);
            let gap_abs = (pcost - dcost).abs();
            let gap_rel = gap_abs / pcost.abs().min(dcost.abs()).max(1.0);
            if (gap_abs < tol.gap_abs || gap_rel < tol.gap_rel)
                && res_primal < tol.feas
                && res_dual < tol.feas
            {
                self.write(out, iter, pcost, dcost);
                return Outcome::Solved;
            }
            if stop(&self.z) {
                out.iterations = iter;
                return Outcome::Stopped;
            }
            if !self.step(degree) {
                return Outcome::Failed;
            }
        }
        Outcome::Failed
    }

    /// The cone layout, A by rows, each second-order cone's columns and the Newton
    /// solve's structure. False for a cone other than R₊ and Q, a size mismatch, or a
    /// structure the low-rank solve does not take.
    fn setup(
        &mut self,
        a: &CscMatrix<f64>,
        q: &[f64],
        cones: &[SupportedConeT<f64>],
        newton: Newton,
    ) -> bool {
        let (m, n) = (a.m, a.n);
        self.blocks.clear();
        let mut row = 0;
        for cone in cones {
            match *cone {
                SupportedConeT::NonnegativeConeT(len) => {
                    self.blocks.push(Block::Nonneg { start: row, len });
                    row += len;
                }
                SupportedConeT::SecondOrderConeT(dim) if dim >= 1 => {
                    self.blocks.push(Block::Soc { start: row, dim });
                    row += dim;
                }
                _ => return false,
            }
        }
        if row != m {
            return false;
        }
        self.transpose(a);
        self.cone_columns(n);
        for v in [
            &mut self.s,
            &mut self.z,
            &mut self.ds,
            &mut self.dz,
            &mut self.rz,
            &mut self.w,
            &mut self.lam,
            &mut self.t,
            &mut self.m1,
            &mut self.m2,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
        for v in [&mut self.dx, &mut self.rx, &mut self.n1, &mut self.n2] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.eta.clear();
        self.eta.resize(self.blocks.len(), 1.0);
        self.cg.resize(m, n);
        self.newton = newton;
        match newton {
            Newton::Dense => {
                self.h.clear();
                self.h.resize(n * n, 0.0);
                true
            }
            Newton::LowRank => {
                let rows = Rows {
                    ptr: &self.row_ptr,
                    col: &self.row_col,
                    val: &self.row_val,
                };
                self.lowrank
                    .setup(&rows, &self.blocks, &self.cone_ptr, &self.cone_cols, q)
            }
        }
    }

    /// Factors H for the current scaling. False on a non-positive pivot.
    fn factor(&mut self) -> bool {
        match self.newton {
            Newton::Dense => {
                self.assemble();
                cholesky(&mut self.h, self.x.len())
            }
            Newton::LowRank => {
                let rows = Rows {
                    ptr: &self.row_ptr,
                    col: &self.row_col,
                    val: &self.row_val,
                };
                self.lowrank.factor(&rows, &self.blocks, &self.w, &self.eta)
            }
        }
    }

    /// CSR of A from its CSC form.
    fn transpose(&mut self, a: &CscMatrix<f64>) {
        bucket_offsets(&mut self.row_ptr, a.m, &a.rowval);
        let nnz = a.rowval.len();
        self.row_col.clear();
        self.row_col.resize(nnz, 0);
        self.row_val.clear();
        self.row_val.resize(nnz, 0.0);
        let next = &mut self.next_entry;
        next.clear();
        next.extend_from_slice(&self.row_ptr);
        for j in 0..a.n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                let r = a.rowval[k];
                self.row_col[next[r]] = j;
                self.row_val[next[r]] = a.nzval[k];
                next[r] += 1;
            }
        }
    }

    /// The sorted columns each second-order cone's rows touch.
    fn cone_columns(&mut self, n: usize) {
        self.cone_ptr.clear();
        self.cone_cols.clear();
        let seen = &mut self.seen;
        seen.clear();
        seen.resize(n, false);
        for block in &self.blocks {
            if let Block::Soc { start, dim } = *block {
                self.cone_ptr.push(self.cone_cols.len());
                let from = self.cone_cols.len();
                for r in start..start + dim {
                    for &j in &self.row_col[self.row_ptr[r]..self.row_ptr[r + 1]] {
                        if !seen[j] {
                            seen[j] = true;
                            self.cone_cols.push(j);
                        }
                    }
                }
                for &j in &self.cone_cols[from..] {
                    seen[j] = false;
                }
                self.cone_cols[from..].sort_unstable();
            }
        }
        self.cone_ptr.push(self.cone_cols.len());
    }

    /// The barrier degree: one per R₊ row and per second-order cone.
    fn degree(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| match *b {
                Block::Nonneg { len, .. } => len,
                Block::Soc { .. } => 1,
            })
            .sum()
    }

    /// r_x = Aᵀz + q and r_z = A x + s − b.
    fn residuals(&mut self, a: &CscMatrix<f64>, b: &[f64], q: &[f64]) {
        self.rx.copy_from_slice(q);
        self.rz.copy_from_slice(&self.s);
        for (r, v) in self.rz.iter_mut().zip(b) {
            *r -= v;
        }
        for j in 0..a.n {
            let mut acc = 0.0;
            for k in a.colptr[j]..a.colptr[j + 1] {
                let r = a.rowval[k];
                acc += a.nzval[k] * self.z[r];
                self.rz[r] += a.nzval[k] * self.x[j];
            }
            self.rx[j] += acc;
        }
    }

    /// One predictor–corrector step. False when the scaling, the factorisation or the
    /// step fails.
    fn step(&mut self, degree: f64) -> bool {
        if !scaling(&self.blocks, &self.s, &self.z, &mut self.w, &mut self.eta) {
            return false;
        }
        let (blocks, w, eta) = (&self.blocks, &self.w, &self.eta);
        apply_w(blocks, w, eta, &self.z, &mut self.lam, false);
        if !self.factor() {
            return false;
        }
        let sz = dot(&self.s, &self.z);
        let mu = sz / degree;
        // Predictor: t = −λ.
        for (t, l) in self.t.iter_mut().zip(&self.lam) {
            *t = -l;
        }
        self.direction();
        let alpha_a = self.largest_step().min(1.0);
        let mut next = 0.0;
        for k in 0..self.s.len() {
            next += (self.s[k] + alpha_a * self.ds[k]) * (self.z[k] + alpha_a * self.dz[k]);
        }
        let sigma = (next / sz).clamp(0.0, 1.0).powi(3);
        if !self.corrector(sigma * mu) {
            return false;
        }
        self.direction();
        let alpha = (0.99 * self.largest_step()).min(1.0);
        if !(alpha > 0.0 && alpha.is_finite()) {
            return false;
        }
        axpy(alpha, &self.dx, &mut self.x);
        axpy(alpha, &self.ds, &mut self.s);
        axpy(alpha, &self.dz, &mut self.z);
        true
    }

    /// The largest α that keeps s + α Δs and z + α Δz in K.
    fn largest_step(&self) -> f64 {
        max_step(&self.blocks, &self.s, &self.ds).min(max_step(&self.blocks, &self.z, &self.dz))
    }

    /// The corrector's right-hand side `t = −λ + λ ⦸ (σμe − (W⁻¹Δs_a) ∘ (WΔz_a))`, from
    /// the predictor's direction in ds, dz. False when λ is on a cone's boundary.
    fn corrector(&mut self, sigma_mu: f64) -> bool {
        let (blocks, w, eta) = (&self.blocks, &self.w, &self.eta);
        apply_w(blocks, w, eta, &self.ds, &mut self.m1, true);
        apply_w(blocks, w, eta, &self.dz, &mut self.m2, false);
        jordan_product(blocks, &self.m1, &self.m2, &mut self.t);
        for v in self.t.iter_mut() {
            *v = -*v;
        }
        add_identity(blocks, sigma_mu, &mut self.t);
        self.m1.copy_from_slice(&self.t);
        if !jordan_divide(blocks, &self.lam, &self.m1, &mut self.t) {
            return false;
        }
        for (t, l) in self.t.iter_mut().zip(&self.lam) {
            *t -= l;
        }
        true
    }

    /// H = Aᵀ W⁻² A, from sparse outer products of A's rows.
    fn assemble(&mut self) {
        let n = self.x.len();
        let rows = Rows {
            ptr: &self.row_ptr,
            col: &self.row_col,
            val: &self.row_val,
        };
        let (h, u, w) = (&mut self.h, &mut self.n1, &self.w);
        h.fill(0.0);
        let mut soc = 0;
        for (b, block) in self.blocks.iter().enumerate() {
            match *block {
                Block::Nonneg { start, len } => {
                    for (r, wr) in w.iter().enumerate().skip(start).take(len) {
                        rows.outer(h, n, r, 1.0 / (wr * wr));
                    }
                }
                Block::Soc { start, dim } => {
                    let c = 1.0 / (self.eta[b] * self.eta[b]);
                    // −A_kᵀJA_k = −a₀a₀ᵀ + Σ_{r≥1} a_r a_rᵀ.
                    rows.outer(h, n, start, -c);
                    for r in start + 1..start + dim {
                        rows.outer(h, n, r, c);
                    }
                    // u = A_kᵀ J w̄ = w̄₀ a₀ − Σ_{r≥1} w̄_r a_r, added as 2c·uuᵀ.
                    for (r, &wr) in w.iter().enumerate().skip(start).take(dim) {
                        let wr = if r == start { wr } else { -wr };
                        for k in rows.ptr[r]..rows.ptr[r + 1] {
                            u[rows.col[k]] += wr * rows.val[k];
                        }
                    }
                    let cols = &self.cone_cols[self.cone_ptr[soc]..self.cone_ptr[soc + 1]];
                    for &i in cols {
                        let ui = 2.0 * c * u[i];
                        for &j in cols {
                            h[i * n + j] += ui * u[j];
                        }
                    }
                    for &i in cols {
                        u[i] = 0.0;
                    }
                    soc += 1;
                }
            }
        }
    }

    /// The Newton direction for the scaled right-hand side `t` (module doc), with H
    /// factored.
    fn direction(&mut self) {
        let n = self.x.len();
        let Self {
            blocks,
            row_ptr,
            row_col,
            row_val,
            h,
            dx,
            ds,
            dz,
            rx,
            rz,
            w,
            eta,
            t,
            m1,
            m2,
            n2,
            newton,
            lowrank,
            cg,
            ..
        } = self;
        let rows = Rows {
            ptr: row_ptr,
            col: row_col,
            val: row_val,
        };
        let scale = |v: &[f64], out: &mut [f64], inverse| apply_w(blocks, w, eta, v, out, inverse);
        // g = W⁻¹(W⁻¹ r_z + t), kept in m2.
        scale(rz, m1, true);
        for (v, t) in m1.iter_mut().zip(t.iter()) {
            *v += t;
        }
        scale(m1, m2, true);
        // Δx = H⁻¹(−r_x − Aᵀg).
        for (d, r) in dx.iter_mut().zip(rx.iter()) {
            *d = -r;
        }
        rows.sub_transposed(m2, dx);
        match newton {
            Newton::Dense => cholesky_solve(h, n, dx),
            Newton::LowRank => {
                let normal = Normal {
                    rows: &rows,
                    blocks,
                    w,
                    eta,
                };
                n2.copy_from_slice(dx);
                normal.pcg(lowrank, n2, dx, cg);
            }
        }
        // Δz = W⁻¹(W⁻¹ A Δx) + g.
        rows.product(dx, m1);
        scale(m1, dz, true);
        scale(dz, m1, true);
        for (dz, (a, g)) in dz.iter_mut().zip(m1.iter().zip(m2.iter())) {
            *dz = a + g;
        }
        // Δs = W(t − W Δz).
        scale(dz, m1, false);
        for (v, t) in m1.iter_mut().zip(t.iter()) {
            *v = t - *v;
        }
        scale(m1, ds, false);
    }

    /// The last iterate's z (after [`Outcome::Stopped`], the one `stop` accepted).
    pub fn dual(&self) -> &[f64] {
        &self.z
    }

    fn write(&self, out: &mut DefaultSolution<f64>, iterations: u32, pcost: f64, dcost: f64) {
        for (dst, src) in [
            (&mut out.x, &self.x),
            (&mut out.s, &self.s),
            (&mut out.z, &self.z),
        ] {
            dst.clear();
            dst.extend_from_slice(src);
        }
        out.status = SolverStatus::Solved;
        out.iterations = iterations;
        out.obj_val = pcost;
        out.obj_val_dual = dcost;
        out.r_prim = inf_norm(&self.rz);
        out.r_dual = inf_norm(&self.rx);
    }
}

/// A by rows.
struct Rows<'a> {
    ptr: &'a [usize],
    col: &'a [usize],
    val: &'a [f64],
}

impl Rows<'_> {
    /// Row r's columns.
    fn cols(&self, r: usize) -> &[usize] {
        &self.col[self.ptr[r]..self.ptr[r + 1]]
    }

    /// Row r's values.
    fn vals(&self, r: usize) -> &[f64] {
        &self.val[self.ptr[r]..self.ptr[r + 1]]
    }

    /// out = A v.
    fn product(&self, v: &[f64], out: &mut [f64]) {
        for (r, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0;
            for k in self.ptr[r]..self.ptr[r + 1] {
                acc += self.val[k] * v[self.col[k]];
            }
            *o = acc;
        }
    }

    /// out −= Aᵀ v.
    fn sub_transposed(&self, v: &[f64], out: &mut [f64]) {
        for (r, &g) in v.iter().enumerate() {
            for k in self.ptr[r]..self.ptr[r + 1] {
                out[self.col[k]] -= self.val[k] * g;
            }
        }
    }

    /// H += c a_r a_rᵀ.
    fn outer(&self, h: &mut [f64], n: usize, r: usize, c: f64) {
        let (lo, hi) = (self.ptr[r], self.ptr[r + 1]);
        for k in lo..hi {
            let (i, vi) = (self.col[k], c * self.val[k]);
            for l in lo..hi {
                h[i * n + self.col[l]] += vi * self.val[l];
            }
        }
    }
}

/// `ptr` such that bucket b's entries are `ptr[b]..ptr[b + 1]` when the keys are sorted
/// by bucket (the offsets of a counting sort).
fn bucket_offsets(ptr: &mut Vec<usize>, buckets: usize, keys: &[usize]) {
    ptr.clear();
    ptr.resize(buckets + 1, 0);
    for &k in keys {
        ptr[k + 1] += 1;
    }
    for b in 0..buckets {
        ptr[b + 1] += ptr[b];
    }
}

/// e, the identity of K: 1 on R₊ rows, (1, 0, …, 0) on each second-order cone.
fn identity(blocks: &[Block], m: usize, out: &mut Vec<f64>) {
    out.clear();
    out.resize(m, 0.0);
    add_identity(blocks, 1.0, out);
}

/// v += c e.
fn add_identity(blocks: &[Block], c: f64, v: &mut [f64]) {
    for block in blocks {
        match *block {
            Block::Nonneg { start, len } => {
                for x in &mut v[start..start + len] {
                    *x += c;
                }
            }
            Block::Soc { start, .. } => v[start] += c,
        }
    }
}

/// ‖u‖_J = √(u₀² − ‖u₁‖²), or None outside the cone's interior.
fn j_norm(u: &[f64]) -> Option<f64> {
    let tail = u[1..].iter().map(|v| v * v).sum::<f64>().sqrt();
    let d = (u[0] - tail) * (u[0] + tail);
    (u[0] > 0.0 && d > 0.0).then(|| d.sqrt())
}

/// The Nesterov–Todd scaling of (s, z) (module doc). False when either leaves its cone's
/// interior.
fn scaling(blocks: &[Block], s: &[f64], z: &[f64], w: &mut [f64], eta: &mut [f64]) -> bool {
    for (b, block) in blocks.iter().enumerate() {
        match *block {
            Block::Nonneg { start, len } => {
                for r in start..start + len {
                    if !(s[r] > 0.0 && z[r] > 0.0) {
                        return false;
                    }
                    w[r] = (s[r] / z[r]).sqrt();
                }
            }
            Block::Soc { start, dim } => {
                let (sk, zk) = (&s[start..start + dim], &z[start..start + dim]);
                let (Some(sn), Some(zn)) = (j_norm(sk), j_norm(zk)) else {
                    return false;
                };
                let gamma = ((1.0 + dot(sk, zk) / (sn * zn)) / 2.0).sqrt();
                let wk = &mut w[start..start + dim];
                wk[0] = (sk[0] / sn + zk[0] / zn) / (2.0 * gamma);
                for k in 1..dim {
                    wk[k] = (sk[k] / sn - zk[k] / zn) / (2.0 * gamma);
                }
                eta[b] = (sn / zn).sqrt();
            }
        }
    }
    true
}

/// out = W v, or W⁻¹ v with `inverse`.
fn apply_w(blocks: &[Block], w: &[f64], eta: &[f64], v: &[f64], out: &mut [f64], inverse: bool) {
    for (b, block) in blocks.iter().enumerate() {
        match *block {
            Block::Nonneg { start, len } => {
                for r in start..start + len {
                    out[r] = if inverse { v[r] / w[r] } else { v[r] * w[r] };
                }
            }
            Block::Soc { start, dim } => {
                let (wk, vk) = (&w[start..start + dim], &v[start..start + dim]);
                let d = dot(&wk[1..], &vk[1..]);
                let ok = &mut out[start..start + dim];
                if inverse {
                    // W⁻¹ = η⁻¹ J W̄ J.
                    let c = vk[0] - d / (1.0 + wk[0]);
                    ok[0] = (wk[0] * vk[0] - d) / eta[b];
                    for k in 1..dim {
                        ok[k] = (vk[k] - c * wk[k]) / eta[b];
                    }
                } else {
                    let c = vk[0] + d / (1.0 + wk[0]);
                    ok[0] = eta[b] * (wk[0] * vk[0] + d);
                    for k in 1..dim {
                        ok[k] = eta[b] * (vk[k] + c * wk[k]);
                    }
                }
            }
        }
    }
}

/// out = u ∘ v: u_r v_r on R₊, (uᵀv, u₀v₁ + v₀u₁) on a second-order cone.
fn jordan_product(blocks: &[Block], u: &[f64], v: &[f64], out: &mut [f64]) {
    for block in blocks {
        match *block {
            Block::Nonneg { start, len } => {
                for r in start..start + len {
                    out[r] = u[r] * v[r];
                }
            }
            Block::Soc { start, dim } => {
                let (uk, vk) = (&u[start..start + dim], &v[start..start + dim]);
                out[start] = dot(uk, vk);
                for k in 1..dim {
                    out[start + k] = uk[0] * vk[k] + vk[0] * uk[k];
                }
            }
        }
    }
}

/// out = λ ⦸ r, the t with λ ∘ t = r. False when λ is on a cone's boundary.
fn jordan_divide(blocks: &[Block], lam: &[f64], r: &[f64], out: &mut [f64]) -> bool {
    for block in blocks {
        match *block {
            Block::Nonneg { start, len } => {
                for k in start..start + len {
                    out[k] = r[k] / lam[k];
                }
            }
            Block::Soc { start, dim } => {
                let (lk, rk) = (&lam[start..start + dim], &r[start..start + dim]);
                let Some(ln) = j_norm(lk) else {
                    return false;
                };
                let t0 = (lk[0] * rk[0] - dot(&lk[1..], &rk[1..])) / (ln * ln);
                out[start] = t0;
                for k in 1..dim {
                    out[start + k] = (rk[k] - t0 * lk[k]) / lk[0];
                }
            }
        }
    }
    true
}

/// The largest α with v + α dv in K (∞ when every α is).
fn max_step(blocks: &[Block], v: &[f64], dv: &[f64]) -> f64 {
    let mut alpha = f64::INFINITY;
    for block in blocks {
        match *block {
            Block::Nonneg { start, len } => {
                for r in start..start + len {
                    if dv[r] < 0.0 {
                        alpha = alpha.min(-v[r] / dv[r]);
                    }
                }
            }
            Block::Soc { start, dim } => {
                alpha = alpha.min(soc_step(&v[start..start + dim], &dv[start..start + dim]));
            }
        }
    }
    alpha
}

/// The first α > 0 where `(v₀ + α d₀)² − ‖v₁ + α d₁‖²` reaches 0, for v in the cone's
/// interior (∞ when it never does).
fn soc_step(v: &[f64], d: &[f64]) -> f64 {
    let qa = d[0] * d[0] - dot(&d[1..], &d[1..]);
    let qb = 2.0 * (v[0] * d[0] - dot(&v[1..], &d[1..]));
    let qc = (v[0] * v[0] - dot(&v[1..], &v[1..])).max(0.0);
    let disc = qb * qb - 4.0 * qa * qc;
    let mut alpha = f64::INFINITY;
    if qa == 0.0 {
        if qb < 0.0 {
            alpha = -qc / qb;
        }
    } else if disc >= 0.0 {
        let root = -(qb + qb.signum() * disc.sqrt()) / 2.0;
        for r in [root / qa, if root != 0.0 { qc / root } else { f64::NAN }] {
            if r > 0.0 {
                alpha = alpha.min(r);
            }
        }
    }
    // The head alone must stay positive as well.
    if d[0] < 0.0 {
        alpha = alpha.min(-v[0] / d[0]);
    }
    alpha
}

/// In-place Cholesky H = L Lᵀ (L in the lower triangle). False on a non-positive pivot.
fn cholesky(h: &mut [f64], n: usize) -> bool {
    let scale = (0..n).fold(0.0_f64, |acc, i| acc.max(h[i * n + i]));
    // A tiny regularisation, as an interior-point KKT solve carries, for the last
    // iterations' ill conditioning.
    let delta = 1e-13 * scale.max(1.0);
    for j in 0..n {
        // Rows 0..=j, then the rows below j.
        let (upper, lower) = h.split_at_mut((j + 1) * n);
        let row_j = &mut upper[j * n..j * n + j + 1];
        let mut d = row_j[j] + delta;
        for &l in &row_j[..j] {
            d -= l * l;
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let row_j = &row_j[..j];
        for row_i in lower.chunks_exact_mut(n) {
            let mut v = row_i[j];
            for (a, b) in row_i[..j].iter().zip(row_j) {
                v -= a * b;
            }
            row_i[j] = v / d;
        }
    }
    true
}

/// Solves L Lᵀ y = rhs in place.
fn cholesky_solve(l: &[f64], n: usize, rhs: &mut [f64]) {
    forward(l, n, rhs);
    backward(l, n, rhs);
}

/// Solves L y = rhs in place (L in the lower triangle of the n × n `l`).
fn forward(l: &[f64], n: usize, rhs: &mut [f64]) {
    for i in 0..n {
        let (done, rest) = rhs.split_at_mut(i);
        let mut v = rest[0];
        for (a, b) in l[i * n..i * n + i].iter().zip(done.iter()) {
            v -= a * b;
        }
        rest[0] = v / l[i * n + i];
    }
}

/// Solves Lᵀ y = rhs in place.
fn backward(l: &[f64], n: usize, rhs: &mut [f64]) {
    for i in (0..n).rev() {
        let (head, done) = rhs.split_at_mut(i + 1);
        let mut v = head[i];
        // Column i of L below the diagonal.
        let below = l.get((i + 1) * n + i..).unwrap_or(&[]);
        for (a, b) in below.iter().step_by(n).zip(done.iter()) {
            v -= a * b;
        }
        head[i] = v / l[i * n + i];
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn inf_norm(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |acc, v| acc.max(v.abs()))
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn soc(dim: usize) -> Vec<Block> {
        vec![Block::Soc { start: 0, dim }]
    }

    #[test]
    fn the_scaling_maps_z_and_s_to_one_point() {
        let blocks = soc(4);
        let s = [3.0, 1.0, -0.5, 0.7];
        let z = [2.0, -0.3, 0.9, 0.2];
        let (mut w, mut eta) = (vec![0.0; 4], vec![1.0]);
        assert!(scaling(&blocks, &s, &z, &mut w, &mut eta));
        let (mut wz, mut winv_s) = (vec![0.0; 4], vec![0.0; 4]);
        apply_w(&blocks, &w, &eta, &z, &mut wz, false);
        apply_w(&blocks, &w, &eta, &s, &mut winv_s, true);
        for k in 0..4 {
            assert!((wz[k] - winv_s[k]).abs() < 1e-12, "{wz:?} {winv_s:?}");
        }
        // W⁻¹ undoes W.
        let mut back = vec![0.0; 4];
        apply_w(&blocks, &w, &eta, &wz, &mut back, true);
        for k in 0..4 {
            assert!((back[k] - z[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn the_jordan_division_inverts_the_product() {
        let blocks = soc(3);
        let lam = [2.0, 0.5, -1.0];
        let t = [0.3, -0.8, 1.5];
        let mut r = vec![0.0; 3];
        jordan_product(&blocks, &lam, &t, &mut r);
        let mut back = vec![0.0; 3];
        assert!(jordan_divide(&blocks, &lam, &r, &mut back));
        for k in 0..3 {
            assert!((back[k] - t[k]).abs() < 1e-12);
        }
    }

    /// A pattern over a random link set of `n` robots with random rates.
    fn random_pattern(
        rng: &mut rand::rngs::StdRng,
        n: usize,
        half_duplex: bool,
        copies: usize,
        reciprocal: bool,
        lp: bool,
    ) -> crate::routing::pattern::Pattern {
        use crate::routing::pattern::{Pattern, link_bit, mask_words, set_bit};
        use nalgebra::DMatrix;
        use rand::RngExt;
        let n1 = n + 1;
        let mut mask = vec![0; mask_words(n1)];
        for i in 1..n1 {
            // Robot n keeps no link, so that its row −a_min − a_Δ ≥ 0 touches a_Δ alone.
            for j in (0..n1).filter(|&j| j != i && i != n && j != n) {
                if rng.random_bool(0.7) {
                    set_bit(&mut mask, link_bit(n1, i, j));
                }
            }
        }
        let mut pat = Pattern::build(n1, &mask, half_duplex, lp, copies, reciprocal);
        let rates: Vec<_> = (0..copies)
            .map(|_| {
                let rbar = DMatrix::from_fn(n1, n1, |_, _| rng.random_range(0.05..1.0));
                let rvar = DMatrix::from_fn(n1, n1, |_, _| rng.random_range(0.001..0.05));
                (rbar, rvar)
            })
            .collect();
        let refs: Vec<_> = rates.iter().map(|(r, v)| (r, v)).collect();
        let a_min: Vec<f64> = (0..n1).map(|i| 0.1 * i as f64).collect();
        pat.fill_copies(&refs, &a_min, 0.84);
        pat
    }

    /// A random point in the interior of K.
    fn interior(rng: &mut rand::rngs::StdRng, blocks: &[Block], m: usize) -> Vec<f64> {
        use rand::RngExt;
        let mut v: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..1.0)).collect();
        for block in blocks {
            match *block {
                Block::Nonneg { start, len } => {
                    for x in &mut v[start..start + len] {
                        *x = rng.random_range(0.01..2.0);
                    }
                }
                Block::Soc { start, dim } => {
                    let tail = v[start + 1..start + dim].iter().map(|x| x * x).sum::<f64>();
                    v[start] = tail.sqrt() + rng.random_range(0.01..1.0);
                }
            }
        }
        v
    }

    #[test]
    fn the_low_rank_solve_matches_the_dense_cholesky() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for (half_duplex, copies, reciprocal, lp) in [
            (false, 1, false, false),
            (true, 1, false, false),
            (false, 1, true, false),
            (false, 2, false, false),
            (true, 2, true, false),
            (false, 1, false, true),
            (true, 1, false, true),
        ] {
            for case in 0..20 {
                let n = 2 + case % 6;
                let pat = random_pattern(&mut rng, n, half_duplex, copies, reciprocal, lp);
                let (m, n) = (pat.a.m, pat.a.n);
                let mut ipm = InteriorPoint::default();
                assert!(ipm.setup(&pat.a, &pat.q, &pat.cones, Newton::Dense));
                ipm.x.resize(n, 0.0);
                let (s, z) = (
                    interior(&mut rng, &ipm.blocks, m),
                    interior(&mut rng, &ipm.blocks, m),
                );
                assert!(scaling(&ipm.blocks, &s, &z, &mut ipm.w, &mut ipm.eta));
                ipm.assemble();
                assert!(cholesky(&mut ipm.h, n));
                let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mut dense = rhs.clone();
                cholesky_solve(&ipm.h, n, &mut dense);
                let rows = Rows {
                    ptr: &ipm.row_ptr,
                    col: &ipm.row_col,
                    val: &ipm.row_val,
                };
                let mut lowrank = LowRank::default();
                assert!(
                    lowrank.setup(&rows, &ipm.blocks, &ipm.cone_ptr, &ipm.cone_cols, &pat.q),
                    "{half_duplex} {copies} {reciprocal} {lp} {case}"
                );
                assert!(lowrank.factor(&rows, &ipm.blocks, &ipm.w, &ipm.eta));
                let mut x = rhs.clone();
                lowrank.solve(&mut x);
                let scale = inf_norm(&dense).max(1.0);
                for (a, b) in x.iter().zip(&dense) {
                    assert!(
                        (a - b).abs() < 1e-8 * scale,
                        "half duplex {half_duplex}, copies {copies}, reciprocal {reciprocal}, \
                         LP {lp}, case {case}: {a} against {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_step_reaches_the_cone_boundary() {
        let v = [2.0, 1.0, 0.0];
        let d = [-1.0, 1.0, 0.0];
        // (2 − α)² = (1 + α)² at α = 0.5.
        assert!((soc_step(&v, &d) - 0.5).abs() < 1e-12);
        // Along the axis the head bounds the step.
        assert!((soc_step(&[1.0, 0.0], &[-2.0, 0.0]) - 0.5).abs() < 1e-12);
        assert_eq!(soc_step(&v, &[1.0, 0.0, 0.0]), f64::INFINITY);
    }
}
