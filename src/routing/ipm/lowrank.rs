//! The interior-point method's Newton system `H Δx = r` as diagonal plus low rank.
//!
//! # Model
//! `H = Aᵀ W⁻² A` is a sum over A's rows: `c_r a_r a_rᵀ` for an R₊ row (`c_r = 1/w_r²`)
//! and, for second-order cone k with `c = η_k⁻²`, `−c a₀a₀ᵀ + c Σ_{r≥1} a_r a_rᵀ +
//! 2c uuᵀ` with `u = A_kᵀ J w̄` (the parent module's doc). In eq. (5) most rows are
//! *short*: each `α_e ≥ 0` row and each deviation row `κ√R̃_e α_e` touches one link (two
//! with the reciprocal variance). A few are *long*: a robot's time budget and its cone's
//! head (the margin row `ā_i − a_i,min − a_Δ`). So
//!
//! ```text
//! H = D + C_B + Σ_{p ∈ P} u_p u_pᵀ − Σ_{q ∈ Q} u_q u_qᵀ,
//! ```
//!
//! with D the short rows' sum, block diagonal over the link columns (1 × 1 blocks, 2 × 2
//! for a robot pair's two directions under the reciprocal variance); C_B the rows that
//! touch only *border* columns; P the long R₊ rows and each cone's u, Q each cone's head,
//! every term scaled by the square root of its weight. The border columns are the
//! objective's (a_Δ, which sits in every margin row) and any column no short row touches.
//!
//! # The solve
//! With S = diag(+I_P, −I_Q) and y = S Uᵀ x, `H x = r` is the augmented system
//! `[D 0 U_D; 0 C_B U_B; U_Dᵀ U_Bᵀ −S] (x_D, x_B, y) = (r_D, r_B, 0)`. Eliminating x_D
//! through D leaves `G = U_Dᵀ D⁻¹ U_D`; eliminating y_P through the positive definite
//! `F = I + G_PP = L Lᵀ` leaves, in v = (x_B, y_Q),
//!
//! ```text
//! T v = (r_B; g_Q) + Kᵀ L⁻¹ g_P,   T = [C_B  U_B,Q; U_B,Qᵀ  I − G_QQ] + KᵀK,
//! ```
//!
//! with `g = −U_Dᵀ D⁻¹ r_D`, `K = L⁻¹ [U_B,Pᵀ  −G_PQ]`, then `y_P = L⁻ᵀ(K v − L⁻¹ g_P)` and
//! `x_D = D⁻¹(r_D − U_D y)`. T is positive definite. By Sylvester's law of inertia,
//! eliminating y first shows that the augmented matrix has `n + |Q|` positive and |P|
//! negative eigenvalues (H is positive definite, −S gives the rest); eliminating D
//! (positive) and −F (negative) instead leaves `|B| + |Q|` positive ones for T, its size.
//! A factorisation costs `O(nnz(A) + |P|³ + |P|²(|B| + |Q|))` instead of the dense
//! `O(n³)`: with every link of 32 robots, |P| = 64, |B| + |Q| = 33 and n = 1025.
//!
//! # Why it exists (beyond the paper)
//! It lets the interior-point method solve large teams' problems, where the dense
//! Cholesky of H costs the cube of the links. The eliminations lose accuracy near
//! convergence, where D spreads over many orders of magnitude (the known weakness of such
//! updates), so the parent uses this solve as the preconditioner of conjugate gradients on
//! H, which recover that accuracy in a few steps where plain refinement stalls or
//! diverges. The discounted LP stays off it (the routing module's choice): D is then the
//! α ≥ 0 rows' alone, and near a degenerate optimum even the preconditioned iterations
//! fail now and then.

use super::{Block, Rows, backward, bucket_offsets, cholesky, cholesky_solve, forward};

const NONE: usize = usize::MAX;

/// How a row of A enters H.
#[derive(Clone, Copy, Debug, PartialEq)]
enum RowKind {
    /// No entries.
    Empty,
    /// Into D: one or two non-border columns.
    Short,
    /// Into C_B: border columns only.
    Border,
    /// A positive term of P.
    Long,
    /// A cone's head, a negative term of Q.
    Head,
}

/// Where a term's values come from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// Row r of A, with the weight of that row.
    Row(usize),
    /// The u of the second-order cone in `blocks[block]`, the `soc`-th cone.
    ConeU { block: usize, soc: usize },
}

/// The factorisation's structure and buffers, reused across iterations and solves.
#[derive(Default)]
pub(super) struct LowRank {
    n: usize,
    kind: Vec<RowKind>,
    /// Per row, its weight in H (c_r, or the cone's η⁻²).
    weight: Vec<f64>,
    /// Per column, its index among the border columns, or NONE.
    border_pos: Vec<usize>,
    border: Vec<usize>,
    /// Per column, the other column of its 2 × 2 block of D, or NONE.
    partner: Vec<usize>,
    /// D's diagonal and each column's entry with its partner.
    d_diag: Vec<f64>,
    d_off: Vec<f64>,
    /// C_B, |B| × |B|.
    c_b: Vec<f64>,
    /// The terms, P first (`p` of them), then Q.
    terms: Vec<Source>,
    p: usize,
    /// Term k's sparse vector: columns `u_col[u_ptr[k]..u_ptr[k + 1]]`, values `u_val`.
    u_ptr: Vec<usize>,
    u_col: Vec<usize>,
    u_val: Vec<f64>,
    /// Per non-border column, its entries in the terms: `(term, index into u_val)`.
    col_ptr: Vec<usize>,
    col_entry: Vec<(usize, usize)>,
    /// (term, index into u_val, border index) of every term entry on a border column.
    border_entry: Vec<(usize, usize, usize)>,
    /// G (k × k), L (p × p), Kᵀ (row j is column j of K, |v| × p), T (|v| × |v|).
    g: Vec<f64>,
    l: Vec<f64>,
    kt: Vec<f64>,
    t: Vec<f64>,
    /// Scratch: a dense column vector, and vectors over the terms and over v.
    acc: Vec<f64>,
    yk: Vec<f64>,
    gp: Vec<f64>,
    v: Vec<f64>,
    covered: Vec<bool>,
    next: Vec<usize>,
}

impl LowRank {
    /// The split of `H` for this structure. False when D would have a block larger than
    /// 2 × 2.
    pub fn setup(
        &mut self,
        rows: &Rows,
        blocks: &[Block],
        cone_ptr: &[usize],
        cone_cols: &[usize],
        q: &[f64],
    ) -> bool {
        let n = q.len();
        let m = rows.ptr.len() - 1;
        self.n = n;
        self.kind.clear();
        self.kind.resize(m, RowKind::Empty);
        for block in blocks {
            if let Block::Soc { start, .. } = *block {
                self.kind[start] = RowKind::Head;
            }
        }
        // A column is border when the objective holds it or no short row covers it.
        self.covered.clear();
        self.covered.resize(n, false);
        for r in 0..m {
            let cols = rows.cols(r);
            if self.kind[r] != RowKind::Head
                && (1..=2).contains(&cols.len())
                && cols.iter().all(|&j| q[j] == 0.0)
            {
                for &j in cols {
                    self.covered[j] = true;
                }
            }
        }
        self.border.clear();
        self.border_pos.clear();
        self.border_pos.resize(n, NONE);
        for (j, &qj) in q.iter().enumerate() {
            if qj != 0.0 || !self.covered[j] {
                self.border_pos[j] = self.border.len();
                self.border.push(j);
            }
        }
        if !self.classify(rows, blocks) {
            return false;
        }
        self.collect_terms(rows, blocks, cone_ptr, cone_cols);
        self.transpose_terms();
        self.weight.clear();
        self.weight.resize(m, 0.0);
        self.d_diag.resize(n, 0.0);
        self.d_off.resize(n, 0.0);
        let (k, nb, nv) = (self.terms.len(), self.border.len(), self.nv());
        self.c_b.resize(nb * nb, 0.0);
        self.g.resize(k * k, 0.0);
        self.l.resize(self.p * self.p, 0.0);
        self.kt.resize(nv * self.p, 0.0);
        self.t.resize(nv * nv, 0.0);
        self.acc.clear();
        self.acc.resize(n, 0.0);
        self.yk.resize(k, 0.0);
        self.gp.resize(self.p, 0.0);
        self.v.resize(nv, 0.0);
        true
    }

    /// |v| = |B| + |Q|.
    fn nv(&self) -> usize {
        self.border.len() + self.terms.len() - self.p
    }

    fn is_border(&self, j: usize) -> bool {
        self.border_pos[j] != NONE
    }

    /// Each row's kind (heads are set) and D's 2 × 2 blocks: the cones' rows first, so
    /// that their pairs (the reciprocal variance's) take D, and a two-column row whose
    /// columns already pair otherwise is long. False when a non-border column is left
    /// without a short row.
    fn classify(&mut self, rows: &Rows, blocks: &[Block]) -> bool {
        self.partner.clear();
        self.partner.resize(self.n, NONE);
        let cone_rows = blocks.iter().flat_map(|b| match *b {
            Block::Soc { start, dim } => start + 1..start + dim,
            Block::Nonneg { .. } => 0..0,
        });
        let nonneg_rows = blocks.iter().flat_map(|b| match *b {
            Block::Nonneg { start, len } => start..start + len,
            Block::Soc { .. } => 0..0,
        });
        let order: Vec<usize> = cone_rows.chain(nonneg_rows).collect();
        self.covered.fill(false);
        for r in order {
            let cols = rows.cols(r);
            let borders = cols.iter().filter(|&&j| self.is_border(j)).count();
            let mut kind = if cols.is_empty() {
                RowKind::Empty
            } else if borders == cols.len() {
                RowKind::Border
            } else if borders == 0 && cols.len() <= 2 {
                RowKind::Short
            } else {
                RowKind::Long
            };
            if let (RowKind::Short, &[e, f]) = (kind, cols) {
                let (pe, pf) = (self.partner[e], self.partner[f]);
                if pe == NONE && pf == NONE {
                    self.partner[e] = f;
                    self.partner[f] = e;
                } else if pe != f {
                    kind = RowKind::Long;
                }
            }
            if kind == RowKind::Short {
                for &j in cols {
                    self.covered[j] = true;
                }
            }
            self.kind[r] = kind;
        }
        (0..self.n).all(|j| self.is_border(j) || self.covered[j])
    }

    /// The terms and their supports: long rows, each cone's u, then the heads.
    fn collect_terms(
        &mut self,
        rows: &Rows,
        blocks: &[Block],
        cone_ptr: &[usize],
        cone_cols: &[usize],
    ) {
        self.terms.clear();
        for (r, kind) in self.kind.iter().enumerate() {
            if *kind == RowKind::Long {
                self.terms.push(Source::Row(r));
            }
        }
        let mut soc = 0;
        for (b, block) in blocks.iter().enumerate() {
            if let Block::Soc { .. } = *block {
                self.terms.push(Source::ConeU { block: b, soc });
                soc += 1;
            }
        }
        self.p = self.terms.len();
        for block in blocks {
            if let Block::Soc { start, .. } = *block {
                self.terms.push(Source::Row(start));
            }
        }
        self.u_ptr.clear();
        self.u_col.clear();
        self.u_ptr.push(0);
        for term in &self.terms {
            match *term {
                Source::Row(r) => self.u_col.extend_from_slice(rows.cols(r)),
                Source::ConeU { soc, .. } => {
                    self.u_col
                        .extend_from_slice(&cone_cols[cone_ptr[soc]..cone_ptr[soc + 1]]);
                }
            }
            self.u_ptr.push(self.u_col.len());
        }
        self.u_val.clear();
        self.u_val.resize(self.u_col.len(), 0.0);
        self.border_entry.clear();
        for k in 0..self.terms.len() {
            for idx in self.u_ptr[k]..self.u_ptr[k + 1] {
                let b = self.border_pos[self.u_col[idx]];
                if b != NONE {
                    self.border_entry.push((k, idx, b));
                }
            }
        }
    }

    /// Per non-border column, the term entries on it.
    fn transpose_terms(&mut self) {
        let n = self.n;
        bucket_offsets(&mut self.col_ptr, n, &self.u_col);
        self.col_entry.clear();
        self.col_entry.resize(self.u_col.len(), (0, 0));
        let next = &mut self.next;
        next.clear();
        next.extend_from_slice(&self.col_ptr[..n]);
        for k in 0..self.terms.len() {
            for idx in self.u_ptr[k]..self.u_ptr[k + 1] {
                let j = self.u_col[idx];
                self.col_entry[next[j]] = (k, idx);
                next[j] += 1;
            }
        }
    }

    /// Factors H for the scaling (w, η). False when F or T is not numerically positive
    /// definite.
    pub fn factor(&mut self, rows: &Rows, blocks: &[Block], w: &[f64], eta: &[f64]) -> bool {
        self.weights(blocks, w, eta);
        self.fill_d(rows);
        self.fill_terms(rows, blocks, w, eta);
        self.fill_g();
        let (p, k, nb, nv) = (self.p, self.terms.len(), self.border.len(), self.nv());
        for i in 0..p {
            self.l[i * p..(i + 1) * p].copy_from_slice(&self.g[i * k..i * k + p]);
            self.l[i * p + i] += 1.0;
        }
        if !cholesky(&mut self.l, p) {
            return false;
        }
        // Kᵀ's rows: E's columns (U_B,Pᵀ, then −G_PQ), each solved with L.
        self.kt.fill(0.0);
        for &(term, idx, b) in &self.border_entry {
            if term < p {
                self.kt[b * p + term] = self.u_val[idx];
            }
        }
        for qi in 0..k - p {
            let row = &mut self.kt[(nb + qi) * p..(nb + qi + 1) * p];
            for (i, e) in row.iter_mut().enumerate() {
                *e = -self.g[i * k + p + qi];
            }
        }
        for row in self.kt.chunks_exact_mut(p.max(1)).take(nv) {
            forward(&self.l, p, row);
        }
        self.fill_t();
        cholesky(&mut self.t, nv)
    }

    /// Each row's weight: 1/w_r² on R₊, η⁻² in a second-order cone.
    fn weights(&mut self, blocks: &[Block], w: &[f64], eta: &[f64]) {
        for (b, block) in blocks.iter().enumerate() {
            match *block {
                Block::Nonneg { start, len } => {
                    let (weight, w) =
                        (&mut self.weight[start..start + len], &w[start..start + len]);
                    for (c, w) in weight.iter_mut().zip(w) {
                        *c = 1.0 / (w * w);
                    }
                }
                Block::Soc { start, dim } => {
                    let c = 1.0 / (eta[b] * eta[b]);
                    self.weight[start..start + dim].fill(c);
                }
            }
        }
    }

    /// D and C_B from the short and border rows.
    fn fill_d(&mut self, rows: &Rows) {
        self.d_diag.fill(0.0);
        self.d_off.fill(0.0);
        self.c_b.fill(0.0);
        let nb = self.border.len();
        for (r, kind) in self.kind.iter().enumerate() {
            let c = self.weight[r];
            let (cols, vals) = (rows.cols(r), rows.vals(r));
            match kind {
                RowKind::Short => {
                    for (&j, &a) in cols.iter().zip(vals) {
                        self.d_diag[j] += c * a * a;
                    }
                    if let (&[e, f], &[ae, af]) = (cols, vals) {
                        self.d_off[e] += c * ae * af;
                        self.d_off[f] += c * ae * af;
                    }
                }
                RowKind::Border => {
                    for (&i, &ai) in cols.iter().zip(vals) {
                        for (&j, &aj) in cols.iter().zip(vals) {
                            let (bi, bj) = (self.border_pos[i], self.border_pos[j]);
                            self.c_b[bi * nb + bj] += c * ai * aj;
                        }
                    }
                }
                _ => {}
            }
        }
    }

    /// Every term's values, scaled by the square root of its weight.
    fn fill_terms(&mut self, rows: &Rows, blocks: &[Block], w: &[f64], eta: &[f64]) {
        for k in 0..self.terms.len() {
            let (lo, hi) = (self.u_ptr[k], self.u_ptr[k + 1]);
            match self.terms[k] {
                Source::Row(r) => {
                    let c = self.weight[r].sqrt();
                    for (u, a) in self.u_val[lo..hi].iter_mut().zip(rows.vals(r)) {
                        *u = c * a;
                    }
                }
                Source::ConeU { block, .. } => {
                    let Block::Soc { start, dim } = blocks[block] else {
                        unreachable!("a cone term names a second-order cone");
                    };
                    // u = A_kᵀ J w̄ = w̄₀ a₀ − Σ_{r≥1} w̄_r a_r, weighted by 2η⁻².
                    for (r, &wr) in w.iter().enumerate().skip(start).take(dim) {
                        let wr = if r == start { wr } else { -wr };
                        for (&j, &a) in rows.cols(r).iter().zip(rows.vals(r)) {
                            self.acc[j] += wr * a;
                        }
                    }
                    let c = (2.0 / (eta[block] * eta[block])).sqrt();
                    for idx in lo..hi {
                        let j = self.u_col[idx];
                        self.u_val[idx] = c * self.acc[j];
                        self.acc[j] = 0.0;
                    }
                }
            }
        }
    }

    /// G = U_Dᵀ D⁻¹ U_D, one block of D at a time.
    fn fill_g(&mut self) {
        let k = self.terms.len();
        self.g.fill(0.0);
        for e in 0..self.n {
            if self.is_border(e) {
                continue;
            }
            let f = self.partner[e];
            let entries = &self.col_entry[self.col_ptr[e]..self.col_ptr[e + 1]];
            if f == NONE {
                let inv = 1.0 / self.d_diag[e];
                for &(ki, ii) in entries {
                    let vi = inv * self.u_val[ii];
                    for &(kj, ij) in entries {
                        self.g[ki * k + kj] += vi * self.u_val[ij];
                    }
                }
            } else if e < f {
                let (de, df, o) = (self.d_diag[e], self.d_diag[f], self.d_off[e]);
                let det = de * df - o * o;
                let (iee, iff, ief) = (df / det, de / det, -o / det);
                let other = &self.col_entry[self.col_ptr[f]..self.col_ptr[f + 1]];
                // [u_e u_f] D_ef⁻¹ [u_e u_f]ᵀ over the terms on either column.
                for (a, ia) in [(entries, iee), (other, iff)] {
                    for &(ki, ii) in a {
                        let vi = ia * self.u_val[ii];
                        for &(kj, ij) in a {
                            self.g[ki * k + kj] += vi * self.u_val[ij];
                        }
                    }
                }
                for &(ki, ii) in entries {
                    let vi = ief * self.u_val[ii];
                    for &(kj, ij) in other {
                        let x = vi * self.u_val[ij];
                        self.g[ki * k + kj] += x;
                        self.g[kj * k + ki] += x;
                    }
                }
            }
        }
    }

    /// T = [C_B U_B,Q; U_B,Qᵀ I − G_QQ] + KᵀK.
    fn fill_t(&mut self) {
        let (p, k, nb, nv) = (self.p, self.terms.len(), self.border.len(), self.nv());
        for i in 0..nv {
            for j in 0..=i {
                let (ri, rj) = (&self.kt[i * p..(i + 1) * p], &self.kt[j * p..(j + 1) * p]);
                let mut v = super::dot(ri, rj);
                if i < nb && j < nb {
                    v += self.c_b[i * nb + j];
                } else if i >= nb && j >= nb {
                    v -= self.g[(p + i - nb) * k + p + j - nb];
                    if i == j {
                        v += 1.0;
                    }
                }
                self.t[i * nv + j] = v;
                self.t[j * nv + i] = v;
            }
        }
        for &(term, idx, b) in &self.border_entry {
            if term >= p {
                let qi = nb + term - p;
                self.t[b * nv + qi] += self.u_val[idx];
                self.t[qi * nv + b] += self.u_val[idx];
            }
        }
    }

    /// Solves H x = r in place, with H factored.
    pub fn solve(&mut self, r: &mut [f64]) {
        let (p, k, nb) = (self.p, self.terms.len(), self.border.len());
        // acc = D⁻¹ r_D; g = −U_Dᵀ acc, kept in yk.
        self.apply_d_inverse(r);
        for kk in 0..k {
            let mut g = 0.0;
            for idx in self.u_ptr[kk]..self.u_ptr[kk + 1] {
                g -= self.u_val[idx] * self.acc[self.u_col[idx]];
            }
            self.yk[kk] = g;
        }
        self.gp.copy_from_slice(&self.yk[..p]);
        forward(&self.l, p, &mut self.gp);
        for (b, &j) in self.border.iter().enumerate() {
            self.v[b] = r[j];
        }
        for (qi, g) in self.yk[p..].iter().enumerate() {
            self.v[nb + qi] = *g;
        }
        for (j, v) in self.v.iter_mut().enumerate() {
            *v += super::dot(&self.kt[j * p..(j + 1) * p], &self.gp);
        }
        cholesky_solve(&self.t, self.v.len(), &mut self.v);
        // y_P = L⁻ᵀ(K v − L⁻¹ g_P), y_Q = v's tail.
        for (i, y) in self.yk[..p].iter_mut().enumerate() {
            let mut acc = -self.gp[i];
            for (j, v) in self.v.iter().enumerate() {
                acc += self.kt[j * p + i] * v;
            }
            *y = acc;
        }
        backward(&self.l, p, &mut self.yk[..p]);
        self.yk[p..].copy_from_slice(&self.v[nb..]);
        // x_D = D⁻¹(r_D − U_D y), x_B = v's head.
        for kk in 0..k {
            let y = self.yk[kk];
            for idx in self.u_ptr[kk]..self.u_ptr[kk + 1] {
                let j = self.u_col[idx];
                if !self.is_border(j) {
                    r[j] -= self.u_val[idx] * y;
                }
            }
        }
        self.apply_d_inverse(r);
        for (j, x) in r.iter_mut().enumerate() {
            let b = self.border_pos[j];
            *x = if b != NONE { self.v[b] } else { self.acc[j] };
        }
    }

    /// acc = D⁻¹ r on the non-border columns (0 on the border).
    fn apply_d_inverse(&mut self, r: &[f64]) {
        for e in 0..self.n {
            let f = self.partner[e];
            self.acc[e] = if self.is_border(e) {
                0.0
            } else if f == NONE {
                r[e] / self.d_diag[e]
            } else {
                let (de, df, o) = (self.d_diag[e], self.d_diag[f], self.d_off[e]);
                (df * r[e] - o * r[f]) / (de * df - o * o)
            };
        }
    }
}
