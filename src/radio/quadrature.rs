//! Quadrature rules for expectations over a standard normal variable.
//!
//! **Gauss–Hermite** (the default, and what the erf rate map uses).
//! With the physicists' nodes `x_k` and weights `w_k` of `∫ e^{−x²} f(x) dx`, an expectation
//! over `Z ~ N(0, 1)` is `E[f(Z)] ≈ Σ_k (w_k / √π) f(√2 x_k)`, exact for polynomials of degree
//! `2K − 1` and exponentially convergent for the entire, slowly growing integrands of the
//! rate maps. The nodes come from Newton's method on the orthonormal Hermite recurrence
//! (Golub and Welsch's eigenvalue route would lose the relative accuracy of the tiny outer
//! weights), with the classical asymptotic starting guesses (Stroud and Secrest; *Numerical
//! Recipes* §4.5).
//!
//! **Composite Gauss–Legendre** on `z ∈ [−10, 10]` (8 nodes per panel, weights `w φ(z)`;
//! the mass outside is 1.5e-23) is the fallback for steep rate maps such as the 802.15.4
//! packet delivery ratio, which rises from 0.01 to 0.99 within 3 dB: there Gauss–Hermite
//! converges slowly, its nodes being spread over the whole normal.

/// Which family a [`NormalRule`] belongs to, and its size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RuleKind {
    /// Gauss–Hermite with this many nodes.
    GaussHermite(usize),
    /// Composite 8-point Gauss–Legendre on `[−10, 10]` with this many panels.
    CompositeLegendre(usize),
}

impl std::fmt::Display for RuleKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RuleKind::GaussHermite(n) => write!(f, "Gauss–Hermite, {n} nodes"),
            RuleKind::CompositeLegendre(p) => {
                write!(f, "composite Gauss–Legendre, {p} panels of 8 nodes")
            }
        }
    }
}

/// Nodes and weights of a rule for `E[f(Z)]`, `Z ~ N(0, 1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalRule {
    kind: RuleKind,
    /// Nodes `z_k = √2 x_k`, ascending.
    nodes: Vec<f64>,
    /// Weights `w_k / √π`; they sum to 1.
    weights: Vec<f64>,
}

impl NormalRule {
    /// The largest rule: beyond it the outer weights underflow and the recurrence
    /// overflows in `f64`.
    pub const MAX_HERMITE_NODES: usize = 256;

    /// The `n`-point rule, `1 ≤ n ≤` [`NormalRule::MAX_HERMITE_NODES`].
    ///
    /// # Panics
    /// If `n` is out of that range (a caller bug).
    pub fn gauss_hermite(n: usize) -> Self {
        assert!(
            (1..=Self::MAX_HERMITE_NODES).contains(&n),
            "a Gauss–Hermite rule has 1..={} nodes, not {n}",
            Self::MAX_HERMITE_NODES
        );
        let (x, w) = physicists_rule(n);
        let inv_sqrt_pi = 1.0 / std::f64::consts::PI.sqrt();
        let mut nodes = Vec::with_capacity(n);
        let mut weights = Vec::with_capacity(n);
        for (xk, wk) in x.iter().zip(&w).rev() {
            nodes.push(std::f64::consts::SQRT_2 * xk);
            weights.push(wk * inv_sqrt_pi);
        }
        Self {
            kind: RuleKind::GaussHermite(n),
            nodes,
            weights,
        }
    }

    /// Composite 8-point Gauss–Legendre on `[−10, 10]` with `panels ≥ 1` panels, weighted
    /// by the normal density.
    pub fn composite_legendre(panels: usize) -> Self {
        // 8-point Gauss–Legendre on [−1, 1] (Abramowitz and Stegun, Table 25.4).
        const X: [f64; 4] = [
            0.183_434_642_495_649_8,
            0.525_532_409_916_329,
            0.796_666_477_413_626_7,
            0.960_289_856_497_536_3,
        ];
        const W: [f64; 4] = [
            0.362_683_783_378_362,
            0.313_706_645_877_887_3,
            0.222_381_034_453_374_5,
            0.101_228_536_290_376_3,
        ];
        const HALF_WIDTH: f64 = 10.0;
        let panels = panels.max(1);
        let h = 2.0 * HALF_WIDTH / panels as f64;
        let mut nodes = Vec::with_capacity(8 * panels);
        let mut weights = Vec::with_capacity(8 * panels);
        for p in 0..panels {
            let mid = -HALF_WIDTH + (p as f64 + 0.5) * h;
            for (x, w) in X
                .iter()
                .rev()
                .map(|&x| -x)
                .zip(W.iter().rev())
                .chain(X.iter().copied().zip(W.iter()))
            {
                let z = mid + 0.5 * h * x;
                nodes.push(z);
                weights.push(0.5 * h * w * crate::stats::norm_pdf(z));
            }
        }
        Self {
            kind: RuleKind::CompositeLegendre(panels),
            nodes,
            weights,
        }
    }

    /// The family and size.
    pub fn kind(&self) -> RuleKind {
        self.kind
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a rule has at least one node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The nodes `z_k` (for `Z ~ N(0, 1)`), ascending.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// The weights, summing to 1.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// `E[f(Z)]` for `Z ~ N(0, 1)`.
    pub fn expect(&self, mut f: impl FnMut(f64) -> f64) -> f64 {
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(&z, &w)| w * f(z))
            .sum()
    }
}

/// Physicists' Gauss–Hermite nodes (descending) and weights for `∫ e^{−x²} f(x) dx`.
///
/// Starting points from the eigenvalues of the Jacobi matrix (Golub–Welsch: zero diagonal,
/// off-diagonal `√(k/2)`), then Newton polish on the orthonormal recurrence, whose
/// derivative also gives the weights `2 / H̃_n'(x)²` to full relative accuracy.
fn physicists_rule(n: usize) -> (Vec<f64>, Vec<f64>) {
    // π^{−1/4}: the orthonormal H̃_0.
    const PIM4: f64 = 0.751_125_544_464_942_5;
    let nf = n as f64;
    let jacobi = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| {
        if i + 1 == j || j + 1 == i {
            (i.max(j) as f64 / 2.0).sqrt()
        } else {
            0.0
        }
    });
    let mut guesses: Vec<f64> = jacobi.symmetric_eigenvalues().iter().copied().collect();
    guesses.sort_by(|a, b| b.total_cmp(a));
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut z = guesses[i];
        let mut pp = 1.0;
        for _ in 0..20 {
            // Orthonormal recurrence: p1 = H̃_n(z), p2 = H̃_{n−1}(z).
            let mut p1 = PIM4;
            let mut p2 = 0.0;
            for j in 1..=n {
                let jf = j as f64;
                let p3 = p2;
                p2 = p1;
                p1 = z * (2.0 / jf).sqrt() * p2 - ((jf - 1.0) / jf).sqrt() * p3;
            }
            pp = (2.0 * nf).sqrt() * p2;
            let dz = p1 / pp;
            z -= dz;
            if dz.abs() <= 1e-15 * z.abs().max(1.0) {
                break;
            }
        }
        x[i] = z;
        x[n - 1 - i] = -z;
        w[i] = 2.0 / (pp * pp);
        w[n - 1 - i] = w[i];
    }
    if n % 2 == 1 {
        // The middle node is exactly 0.
        x[n / 2] = 0.0;
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// E[Z^{2m}] = (2m − 1)!!.
    fn double_factorial_odd(m: u32) -> f64 {
        (1..=m).map(|k| (2 * k - 1) as f64).product()
    }

    #[test]
    fn rule_integrates_normal_moments_exactly() {
        for n in [1, 2, 3, 5, 8, 16, 33, 64, 128, 256] {
            let gh = NormalRule::gauss_hermite(n);
            let total: f64 = gh.weights().iter().sum();
            assert!((total - 1.0).abs() < 1e-13, "n = {n}: Σw = {total}");
            // Exact up to degree 2n − 1; check even moments within that range.
            for m in 0..(n as u32).min(10) {
                let exact = double_factorial_odd(m);
                let got = gh.expect(|z| z.powi(2 * m as i32));
                assert!(
                    (got - exact).abs() < 1e-11 * exact,
                    "n = {n}, E[Z^{}] = {got}, want {exact}",
                    2 * m
                );
                let odd = gh.expect(|z| z.powi(2 * m as i32 + 1));
                assert!(
                    odd.abs() < 1e-11 * exact.max(1.0),
                    "n = {n}: odd moment {odd}"
                );
            }
        }
    }

    #[test]
    fn rule_converges_on_lognormal_mean() {
        // E[e^{sZ}] = e^{s²/2}: entire integrand, as for the rate maps.
        let s = 0.65;
        let exact = (0.5_f64 * s * s).exp();
        let gh = NormalRule::gauss_hermite(32);
        assert!((gh.expect(|z| (s * z).exp()) - exact).abs() < 1e-14);
    }

    #[test]
    fn composite_legendre_integrates_normal_moments() {
        let rule = NormalRule::composite_legendre(40);
        assert!((rule.expect(|_| 1.0) - 1.0).abs() < 1e-14);
        assert!((rule.expect(|z| z * z) - 1.0).abs() < 1e-14);
        assert!((rule.expect(|z| z.powi(4)) - 3.0).abs() < 1e-13);
        assert!(rule.nodes().windows(2).all(|p| p[0] < p[1]));
    }

    #[test]
    fn nodes_ascend_and_are_symmetric() {
        let gh = NormalRule::gauss_hermite(41);
        let z = gh.nodes();
        assert!(z.windows(2).all(|p| p[0] < p[1]));
        for k in 0..z.len() {
            assert!((z[k] + z[z.len() - 1 - k]).abs() < 1e-12);
        }
    }
}
