//! The conic structure of eq. (5) (or of its discounted LP) for one pruned link set.
//!
//! Variables `x = (α_e for the kept links e, a_Δ)`, objective `min −a_Δ`, constraints
//! `A x + s = b` with `s` in `K = R₊^{L+N+I} × Q^{1+d_1} × … ` in this row order:
//!
//! | rows            | cone | meaning                                              |
//! |-----------------|------|------------------------------------------------------|
//! | one per link    | R₊   | `α_e ≥ 0`                                            |
//! | one per robot   | R₊   | `Σ_j α_ij ≤ 1` (half-duplex: `+ Σ_j α_ji`)            |
//! | isolated robots | R₊   | `−a_i,min − a_Δ ≥ 0` (no kept link touches i)         |
//! | per robot i     | Q    | `(ā_i − a_i,min − a_Δ, κ√R̃_e α_e for e ∋ i)`         |
//!
//! In the LP variant the cone block of robot i is the single R₊ row
//! `ā_i − a_i,min − a_Δ ≥ 0`, with discounted rates.
//!
//! With the reciprocal variance (`reciprocal` in [`Pattern::build`]) the two directions of
//! a robot pair {i, j} share one deviation row in each of the two robots' blocks,
//! `κ(√R̃_ij α_ij − √R̃_ji α_ji)` (oriented from the lower index to the higher; the sign
//! of a cone entry does not change its norm), so robot i's block has one deviation row
//! per neighbour instead of one per directed link.
//!
//! A *joint* pattern ([`Pattern::build`] with `copies` = 2) holds the cone blocks twice,
//! one copy per configuration, over the same α and a_Δ: its optimum is the α with the
//! largest smaller margin at both configurations (the joint solve of the planner's handover
//! rules, [`crate::planner::handover`]).
//!
//! The sparsity pattern depends only on the kept link set (the mask), so it is built once
//! per mask; [`Pattern::fill`] rewrites the numeric values in place for new rates.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSolution, DefaultSolver, NonnegativeConeT, SecondOrderConeT, SupportedConeT,
};
use nalgebra::DMatrix;

use super::dual::DualCertificate;

const NONE: usize = usize::MAX;

/// Bit `link_bit(n, i, j)` of the mask is link i → j (i in 1..=N, j in 0..=N, j ≠ i).
#[inline]
pub(crate) fn link_bit(n1: usize, i: usize, j: usize) -> usize {
    (i - 1) * n1 + j
}

/// Words needed for a mask over N+1 nodes.
#[inline]
pub(crate) fn mask_words(n1: usize) -> usize {
    (n1.saturating_sub(1) * n1).div_ceil(64).max(1)
}

/// Positions in `A.nzval` of one link column's entries.
#[derive(Clone, Copy, Debug)]
struct LinkSlots {
    /// Mean-rate entry in the sender's margin row (−R̄).
    mean_i: usize,
    /// Deviation entry in the sender's cone (−κ√R̃), or NONE (LP).
    sd_i: usize,
    /// Mean-rate entry in the receiver's margin row (+R̄), or NONE (j = 0).
    mean_j: usize,
    /// Deviation entry in the receiver's cone, or NONE.
    sd_j: usize,
}

/// Conic data of one mask, plus the solver built on it (kept for value updates).
pub(crate) struct Pattern {
    /// The mask this pattern was built for.
    pub mask: Vec<u64>,
    /// Kept links (i, j), in column order.
    pub links: Vec<(usize, usize)>,
    /// Configurations the cone blocks are repeated for (1, or 2 for a joint pattern).
    pub copies: usize,
    /// Slots of link e in copy c at `e * copies + c`.
    slots: Vec<LinkSlots>,
    /// (row, robot) of the rows whose right-hand side is −a_i,min (isolated robots once, then
    /// every copy's margin rows).
    amin_rows: Vec<(usize, usize)>,
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
    /// The solver set up on this pattern, when solver reuse is on.
    pub solver: Option<DefaultSolver<f64>>,
    /// relaynet's interior-point method's solution of the last values, and whether it
    /// solved them (else `solver` did).
    pub ipm_solution: Option<DefaultSolution<f64>>,
    pub ipm_solved: bool,
    /// Logical clock of the last use, for LRU eviction.
    pub last_used: u64,
    /// The rate unit of the last [`fill`](Self::fill): every cone row is divided by it.
    pub unit: f64,
    /// The two directions of a robot pair share their deviation rows (the reciprocal
    /// variance).
    reciprocal: bool,
    /// The first row past the budgets: the rows whose duals [`bound`](Self::bound) uses.
    bound_row0: usize,
}

/// One entry of a column before sorting: (row, which slot it is).
#[derive(Clone, Copy)]
enum Slot {
    Const(f64),
    MeanI(usize),
    SdI(usize),
    MeanJ(usize),
    SdJ(usize),
}

/// Where each row block of a pattern lies (see the module doc's table).
struct RowLayout {
    /// N+1.
    n1: usize,
    /// First budget row (robot i's is `budget_row0 + i − 1`).
    budget_row0: usize,
    /// (row, robot) of the rows with right-hand side −a_i,min, as in [`Pattern`].
    amin_rows: Vec<(usize, usize)>,
    /// `margin_row[c * n1 + i]`: first row of robot i's cone block in copy c.
    margin_row: Vec<usize>,
    /// `next_sd[c * n1 + i]`: the next free deviation row of that block.
    next_sd: Vec<usize>,
    /// With the reciprocal variance, `pair_row[(c * n1 + i) * n1 + j]`: the deviation row
    /// of robot i's block in copy c that the pair {i, j} shares (NONE until its first
    /// link takes it). Empty otherwise.
    pair_row: Vec<usize>,
    /// The cones, R₊ rows first.
    cones: Vec<SupportedConeT<f64>>,
    /// Number of rows.
    m: usize,
}

impl RowLayout {
    /// Rows for `n_links` kept links with `degree[i]` of them touching robot i: links,
    /// budgets, isolated robots, then each copy's cone blocks (a single R₊ row per robot
    /// in the LP variant).
    fn new(n_links: usize, degree: &[usize], lp: bool, copies: usize, reciprocal: bool) -> Self {
        let n1 = degree.len();
        let n = n1 - 1;
        let budget_row0 = n_links;
        let mut row = n_links + n;
        let mut amin_rows = Vec::with_capacity(n);
        for (i, &d) in degree.iter().enumerate().skip(1) {
            if d == 0 {
                amin_rows.push((row, i));
                row += 1;
            }
        }
        let mut nonneg = row;
        let mut margin_row = vec![NONE; copies * n1];
        let mut next_sd = vec![NONE; copies * n1];
        let mut socs = Vec::new();
        for c in 0..copies {
            for i in 1..n1 {
                if degree[i] == 0 {
                    continue;
                }
                margin_row[c * n1 + i] = row;
                amin_rows.push((row, i));
                next_sd[c * n1 + i] = row + 1;
                if lp {
                    row += 1;
                    nonneg += 1;
                } else {
                    row += 1 + degree[i];
                    socs.push(SecondOrderConeT(1 + degree[i]));
                }
            }
        }
        let mut cones = vec![NonnegativeConeT(nonneg)];
        cones.extend(socs);
        let pair_row = if reciprocal && !lp {
            vec![NONE; copies * n1 * n1]
        } else {
            Vec::new()
        };
        Self {
            n1,
            budget_row0,
            amin_rows,
            margin_row,
            next_sd,
            pair_row,
            cones,
            m: row,
        }
    }

    /// The deviation row in robot `owner`'s block of copy `c` for its link with `other`:
    /// the block's next free row, or, with the reciprocal variance and a robot `other`,
    /// the row the pair {owner, other} shares (taken at the pair's first link).
    fn deviation_row(&mut self, c: usize, owner: usize, other: usize) -> usize {
        let block = c * self.n1 + owner;
        if other >= 1 && !self.pair_row.is_empty() {
            let k = block * self.n1 + other;
            if self.pair_row[k] == NONE {
                self.pair_row[k] = self.next_sd[block];
                self.next_sd[block] += 1;
            }
            return self.pair_row[k];
        }
        let row = self.next_sd[block];
        self.next_sd[block] += 1;
        row
    }
}

/// The kept links (i, j) of `mask` over N+1 = `n1` nodes, in column order.
fn kept_links(n1: usize, mask: &[u64]) -> Vec<(usize, usize)> {
    let mut links = Vec::new();
    for i in 1..n1 {
        for j in 0..n1 {
            if j != i && bit(mask, link_bit(n1, i, j)) {
                links.push((i, j));
            }
        }
    }
    links
}

/// Deviation rows of each node's cone (the base's entry is unused): the kept links
/// touching it, or with `reciprocal` its sink link and the robots it has a kept link to
/// or from.
fn robot_degrees(n1: usize, links: &[(usize, usize)], reciprocal: bool) -> Vec<usize> {
    let mut degree = vec![0usize; n1];
    let mut seen = vec![false; if reciprocal { n1 * n1 } else { 0 }];
    for &(i, j) in links {
        if reciprocal && j >= 1 && std::mem::replace(&mut seen[i.min(j) * n1 + i.max(j)], true) {
            // The pair's other direction already took its rows.
            continue;
        }
        degree[i] += 1;
        if j >= 1 {
            degree[j] += 1;
        }
    }
    degree
}

/// `A` in compressed columns with the rate entries left at 0, and the positions of those
/// entries per link and copy.
struct Columns {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    slots: Vec<LinkSlots>,
    /// Scratch: the column being built, as (row, slot) entries.
    col: Vec<(usize, Slot)>,
}

impl Columns {
    fn with_capacity(n_links: usize, copies: usize) -> Self {
        let mut colptr = Vec::with_capacity(n_links + 2);
        colptr.push(0);
        Self {
            colptr,
            rowval: Vec::new(),
            nzval: Vec::new(),
            slots: Vec::with_capacity(n_links * copies),
            col: Vec::with_capacity(3 + 4 * copies),
        }
    }

    /// Link i → j's column: its `α_e ≥ 0` row `e`, the budget rows, and in each copy the
    /// mean and deviation entries of the sender's and (unless j is the base) the
    /// receiver's cone block, in the block's deviation row for the link
    /// ([`RowLayout::deviation_row`]).
    fn push_link(
        &mut self,
        e: usize,
        (i, j): (usize, usize),
        rows: &mut RowLayout,
        half_duplex: bool,
        lp: bool,
        copies: usize,
    ) {
        let n1 = rows.n1;
        let col = &mut self.col;
        col.clear();
        col.push((e, Slot::Const(-1.0)));
        col.push((rows.budget_row0 + i - 1, Slot::Const(1.0)));
        if half_duplex && j >= 1 {
            col.push((rows.budget_row0 + j - 1, Slot::Const(1.0)));
        }
        for c in 0..copies {
            let (ri, rj) = (c * n1 + i, c * n1 + j);
            col.push((rows.margin_row[ri], Slot::MeanI(c)));
            if !lp {
                col.push((rows.deviation_row(c, i, j), Slot::SdI(c)));
            }
            if j >= 1 {
                col.push((rows.margin_row[rj], Slot::MeanJ(c)));
                if !lp {
                    col.push((rows.deviation_row(c, j, i), Slot::SdJ(c)));
                }
            }
        }
        self.finish_column(copies);
    }

    /// Appends the scratch column's entries, sorted by row, recording where the rate
    /// entries of each copy went.
    fn finish_column(&mut self, copies: usize) {
        self.col.sort_by_key(|&(r, _)| r);
        let empty = LinkSlots {
            mean_i: NONE,
            sd_i: NONE,
            mean_j: NONE,
            sd_j: NONE,
        };
        let first = self.slots.len();
        self.slots.resize(first + copies, empty);
        for &(r, slot) in &self.col {
            let k = self.rowval.len();
            self.rowval.push(r);
            self.nzval.push(match slot {
                Slot::Const(v) => v,
                _ => 0.0,
            });
            let s = &mut self.slots[first..];
            match slot {
                Slot::Const(_) => {}
                Slot::MeanI(c) => s[c].mean_i = k,
                Slot::SdI(c) => s[c].sd_i = k,
                Slot::MeanJ(c) => s[c].mean_j = k,
                Slot::SdJ(c) => s[c].sd_j = k,
            }
        }
        self.colptr.push(self.rowval.len());
    }

    /// The a_Δ column: +1 in every row of the form ā_i − a_i,min − a_Δ ≥ 0.
    fn push_delta(&mut self, amin_rows: &[(usize, usize)]) {
        let mut delta_rows: Vec<usize> = amin_rows.iter().map(|&(r, _)| r).collect();
        delta_rows.sort_unstable();
        for r in delta_rows {
            self.rowval.push(r);
            self.nzval.push(1.0);
        }
        self.colptr.push(self.rowval.len());
    }
}

impl Pattern {
    /// The solution of the last solve on this pattern: the interior-point method's
    /// when it solved, else the Clarabel solver's.
    pub fn solution(&self) -> Option<&DefaultSolution<f64>> {
        if self.ipm_solved {
            self.ipm_solution.as_ref()
        } else {
            self.solver.as_ref().map(|s| &s.solution)
        }
    }
}

impl Pattern {
    /// Builds the structure for N+1 = `n1` nodes and the links set in `mask`, with the
    /// margin rows (and cones) repeated for `copies` configurations; with `reciprocal`
    /// (ignored by the LP) the deviation rows of the reciprocal variance.
    pub fn build(
        n1: usize,
        mask: &[u64],
        half_duplex: bool,
        lp: bool,
        copies: usize,
        reciprocal: bool,
    ) -> Self {
        assert!(copies >= 1, "a pattern needs one configuration");
        let n = n1 - 1;
        let reciprocal = reciprocal && !lp;
        let links = kept_links(n1, mask);
        let n_links = links.len();
        let degree = robot_degrees(n1, &links, reciprocal);
        let mut rows = RowLayout::new(n_links, &degree, lp, copies, reciprocal);
        let mut cols = Columns::with_capacity(n_links, copies);
        for (e, &link) in links.iter().enumerate() {
            cols.push_link(e, link, &mut rows, half_duplex, lp, copies);
        }
        cols.push_delta(&rows.amin_rows);

        let n_vars = n_links + 1;
        let a = CscMatrix::new(rows.m, n_vars, cols.colptr, cols.rowval, cols.nzval);
        let mut b = vec![0.0; rows.m];
        b[rows.budget_row0..rows.budget_row0 + n].fill(1.0);
        let mut q = vec![0.0; n_vars];
        q[n_links] = -1.0;
        Pattern {
            mask: mask.to_vec(),
            links,
            copies,
            slots: cols.slots,
            amin_rows: rows.amin_rows,
            p: CscMatrix::zeros((n_vars, n_vars)),
            q,
            a,
            b,
            cones: rows.cones,
            solver: None,
            ipm_solution: None,
            ipm_solved: false,
            last_used: 0,
            unit: 1.0,
            reciprocal,
            bound_row0: rows.budget_row0 + n,
        }
    }

    /// Writes the numeric values for rates (R̄, R̃), requirements and κ, and returns the
    /// rate unit `u` they are expressed in: every cone row is divided by the largest kept
    /// R̄, so that the data are O(1) whatever the rate units (a cone is invariant under
    /// positive scaling, and the solver's slack variable is then a_Δ/u). In the LP
    /// variant `rbar` holds the discounted rates and `rvar`/`kappa` are unused.
    pub fn fill(
        &mut self,
        rbar: &DMatrix<f64>,
        rvar: &DMatrix<f64>,
        a_min: &[f64],
        kappa: f64,
    ) -> f64 {
        self.fill_copies(&[(rbar, rvar)], a_min, kappa)
    }

    /// [`fill`](Self::fill) with the rates of each copy's configuration; the unit is the
    /// largest kept R̄ over all of them, since a_Δ is shared.
    pub fn fill_copies(
        &mut self,
        rates: &[(&DMatrix<f64>, &DMatrix<f64>)],
        a_min: &[f64],
        kappa: f64,
    ) -> f64 {
        assert_eq!(rates.len(), self.copies, "one (R̄, R̃) per copy");
        let unit = rates
            .iter()
            .flat_map(|(rbar, _)| self.links.iter().map(|&(i, j)| rbar[(i, j)]))
            .fold(0.0, f64::max);
        let unit = if unit > 0.0 && unit.is_finite() {
            unit
        } else {
            1.0
        };
        let inv = 1.0 / unit;
        let nz = &mut self.a.nzval;
        let copies = self.copies;
        for (e, &(i, j)) in self.links.iter().enumerate() {
            for (c, (rbar, rvar)) in rates.iter().enumerate() {
                let s = &self.slots[e * copies + c];
                let r = rbar[(i, j)] * inv;
                nz[s.mean_i] = -r;
                if s.mean_j != NONE {
                    nz[s.mean_j] = r;
                }
                if s.sd_i != NONE {
                    let mut sd = -kappa * rvar[(i, j)].sqrt() * inv;
                    if self.reciprocal && j >= 1 && i > j {
                        // The pair's row is κ(√R̃_ji α_ji − √R̃_ij α_ij) for j < i.
                        sd = -sd;
                    }
                    nz[s.sd_i] = sd;
                    if s.sd_j != NONE {
                        nz[s.sd_j] = sd;
                    }
                }
            }
        }
        for &(r, i) in &self.amin_rows {
            self.b[r] = -a_min[i] * inv;
        }
        self.unit = unit;
        unit
    }
}

impl Pattern {
    /// An upper bound on a_Δ* (in rate units) for the pattern's current values, from any
    /// point z of the cone K: the dual bound of `dual.rs` computed on the pattern's own
    /// rows, so for one configuration or a joint pattern's two alike. With z̃ = t z on the
    /// rows past the budgets (margin, isolated and deviation rows; z̃ = 0 on the α ≥ 0 and
    /// budget rows, which the polytope keeps instead) and t chosen so that a_Δ's column
    /// cancels, every feasible x has `qᵀx ≥ (q + Aᵀz̃)ᵀx − bᵀz̃`; minimising the right-hand
    /// side over the full-duplex budget polytope (a superset of the half-duplex one)
    /// separates by sender:
    ///
    /// ```text
    /// a_Δ*/u ≤ bᵀz̃ − Σ_i min(0, min_j g_ij),   g = (Aᵀz̃)_α.
    /// ```
    ///
    /// +∞ when z gives no bound (a_Δ's column does not meet z's positive part).
    pub fn bound(&self, z: &[f64]) -> f64 {
        let a = &self.a;
        let delta = a.n - 1;
        let first = self.bound_row0;
        let col = |j: usize| (a.colptr[j]..a.colptr[j + 1]).map(|k| (a.rowval[k], a.nzval[k]));
        let coef: f64 = col(delta).map(|(r, v)| v * z[r]).sum();
        if !(coef > 0.0 && coef.is_finite()) {
            return f64::INFINITY;
        }
        let t = -self.q[delta] / coef;
        let bz: f64 = (first..a.m).map(|r| self.b[r] * z[r]).sum();
        // Σ_i min(0, min_j g_ij): the links come grouped by sender (`kept_links`).
        let (mut total, mut sender, mut least) = (0.0, 0, 0.0_f64);
        for (e, &(i, _)) in self.links.iter().enumerate() {
            if i != sender {
                total += least;
                (sender, least) = (i, 0.0);
            }
            let g: f64 = col(e)
                .filter(|&(r, _)| r >= first)
                .map(|(r, v)| v * z[r])
                .sum();
            least = least.min(self.q[e] + t * g);
        }
        total += least;
        self.unit * (t * bz - total)
    }

    /// Fills `cert` from Clarabel's dual `z` of a solve on this (SOCP) pattern: λ_i is the
    /// dual of robot i's margin row and μ those of its deviation rows, both normalised by
    /// Σλ (the bound is invariant under that scaling, and the dual cone is a cone). The
    /// row unit cancels in the normalisation. Returns false when z gives no usable
    /// certificate (Σλ not positive and finite).
    ///
    /// With the reciprocal variance a pair's rows carry both directions: with M the sum
    /// of the duals of the pair's two rows, `m_ij = M` and `m_ji = −M` for i < j (the
    /// orientation of the rows), for the direction the solve had pruned as well, which
    /// takes the same rows once it is kept.
    pub fn dual_certificate(&self, z: &[f64], cert: &mut DualCertificate) -> bool {
        // A joint pattern's duals bound the joint problem, not eq. (5) at one state.
        if self.copies != 1 {
            return false;
        }
        let total: f64 = self.amin_rows.iter().map(|&(r, _)| z[r]).sum();
        if !(total > 0.0 && total.is_finite()) {
            return false;
        }
        let inv = 1.0 / total;
        cert.lambda.fill(0.0);
        cert.m.fill(0.0);
        for &(r, i) in &self.amin_rows {
            cert.lambda[i] = z[r].max(0.0) * inv;
        }
        let rows = &self.a.rowval;
        for (&(i, j), s) in self.links.iter().zip(&self.slots) {
            let mut m = 0.0;
            if s.sd_i != NONE {
                m += z[rows[s.sd_i]];
            }
            if s.sd_j != NONE {
                m += z[rows[s.sd_j]];
            }
            if self.reciprocal && j >= 1 {
                let (lo, hi) = (i.min(j), i.max(j));
                cert.m[(lo, hi)] = m * inv;
                cert.m[(hi, lo)] = -m * inv;
            } else {
                cert.m[(i, j)] = m * inv;
            }
        }
        true
    }
}

#[inline]
pub(crate) fn bit(mask: &[u64], k: usize) -> bool {
    mask[k / 64] >> (k % 64) & 1 == 1
}

#[inline]
pub(crate) fn set_bit(mask: &mut [u64], k: usize) {
    mask[k / 64] |= 1 << (k % 64);
}

/// The restricted problem's dual (λ, μ, ν) in rate units, extended to every link.
#[derive(Clone, Debug)]
pub(crate) struct Duals {
    /// λ_i, normalised to Σλ = 1 (entry 0 is 0: the sink has no constraint).
    pub lambda: Vec<f64>,
    /// ν_i of the budget rows, in rate units (entry 0 unused).
    pub nu: Vec<f64>,
    /// m_ij = μ_i,ij + μ_j,ij for the links of W, zero for the others (with the reciprocal
    /// variance, ± the pair's multipliers for both directions of a pair in W).
    pub m: DMatrix<f64>,
    /// Scratch: ‖μ_i‖² per node.
    pub norm2: Vec<f64>,
}

impl Duals {
    pub fn zeros(n1: usize) -> Self {
        Self {
            lambda: vec![0.0; n1],
            nu: vec![0.0; n1],
            m: DMatrix::zeros(n1, n1),
            norm2: vec![0.0; n1],
        }
    }
}

impl Pattern {
    /// Fills `out` with the dual (λ, μ, ν) of a solve on this (single-configuration SOCP)
    /// pattern from Clarabel's dual `z`, in rate units for a solve whose rows were divided
    /// by `unit` (see `columns.rs`): λ_i from robot i's margin (or isolated) row, μ from its
    /// deviation rows, summed per link into m_ij, ν_i from its budget row, all divided by
    /// Σλ. Each μ_i is scaled down, if needed, to ‖μ_i‖ ≤ λ_i and negative λ, ν are set
    /// to 0, so that the point lies in the dual cone exactly, whatever the solver's
    /// tolerance, and the bound it gives is valid. Links outside the pattern get m = 0.
    /// False when z gives no usable point (Σλ not positive and finite).
    ///
    /// With the reciprocal variance a pair's rows carry both directions, as in
    /// [`dual_certificate`](Self::dual_certificate): `m_ij = M`, `m_ji = −M` (i < j) for the
    /// sum M of the pair's two (scaled) row duals, also for a direction outside the
    /// pattern.
    pub fn duals(&self, z: &[f64], unit: f64, out: &mut Duals) -> bool {
        assert_eq!(self.copies, 1, "duals of a single-configuration pattern");
        let total: f64 = self.amin_rows.iter().map(|&(r, _)| z[r].max(0.0)).sum();
        if !(total > 0.0 && total.is_finite()) {
            return false;
        }
        let inv = 1.0 / total;
        out.lambda.fill(0.0);
        out.norm2.fill(0.0);
        for &(r, i) in &self.amin_rows {
            out.lambda[i] = z[r].max(0.0);
        }
        let rows = &self.a.rowval;
        let sd = |slot: usize| if slot == NONE { 0.0 } else { z[rows[slot]] };
        let n1 = out.lambda.len();
        // A pair's shared rows count once: at the link from the lower index when both
        // directions are in the pattern.
        let shared = |i: usize, j: usize| {
            self.reciprocal && j >= 1 && i > j && bit(&self.mask, link_bit(n1, j, i))
        };
        for (&(i, j), s) in self.links.iter().zip(&self.slots) {
            if shared(i, j) {
                continue;
            }
            out.norm2[i] += sd(s.sd_i).powi(2);
            if j >= 1 {
                out.norm2[j] += sd(s.sd_j).powi(2);
            }
        }
        // The factor that brings μ_i into the ball of radius λ_i, and the normalisation.
        for (norm2, &l) in out.norm2.iter_mut().zip(&out.lambda) {
            let norm = norm2.sqrt();
            *norm2 = if norm > l { l / norm * inv } else { inv };
        }
        out.m.fill(0.0);
        for (&(i, j), s) in self.links.iter().zip(&self.slots) {
            let mut m = sd(s.sd_i) * out.norm2[i];
            if j >= 1 {
                m += sd(s.sd_j) * out.norm2[j];
            }
            if self.reciprocal && j >= 1 {
                let (lo, hi) = (i.min(j), i.max(j));
                out.m[(lo, hi)] = m;
                out.m[(hi, lo)] = -m;
            } else {
                out.m[(i, j)] = m;
            }
        }
        for l in &mut out.lambda {
            *l *= inv;
        }
        let budget_row0 = self.links.len();
        out.nu[0] = 0.0;
        for i in 1..out.nu.len() {
            out.nu[i] = z[budget_row0 + i - 1].max(0.0) * unit * inv;
        }
        true
    }
}
