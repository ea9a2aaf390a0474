//! Closed-form evaluation of a fixed routing α: the end-to-end moments of eq. (1), the
//! Gaussian reliability `Φ((ā_i − a_i,min)/√ã_i)` and the robust margin of eq. (5).
//!
//! Each takes the [`Variance`] form the SOCP was solved with, so that the margin it
//! reports is the one the solve certified.
//!
//! These run at every EXTEND step (Algorithm 2, line 5), so they allocate nothing and
//! read the matrices in place.

use nalgebra::DMatrix;

use super::Variance;
use crate::stats::norm_cdf;

/// Panics unless α, R̄, R̃ are square of the same size and every slice has that length.
fn check_dims(alpha: &DMatrix<f64>, rbar: &DMatrix<f64>, rvar: &DMatrix<f64>, lens: &[usize]) {
    let n1 = alpha.nrows();
    assert!(
        alpha.is_square() && rbar.shape() == (n1, n1) && rvar.shape() == (n1, n1),
        "routing: alpha {:?}, rbar {:?} and rvar {:?} must be square of one size",
        alpha.shape(),
        rbar.shape(),
        rvar.shape()
    );
    for &len in lens {
        assert_eq!(
            len, n1,
            "routing: per-node slices must have length N+1 = {n1}"
        );
    }
}

/// Eq. (1): the end-to-end rate of node `i ≥ 1` under routing `alpha` and link rates
/// `rates`, what it sends minus what it relays for others,
/// `a_i = Σ_j α_ij R_ij − Σ_{j≥1} α_ji R_ji`. Node 0 (the sink) does not transmit, so row 0
/// of α never counts as incoming. With the mean rates R̄ this is ā_i; with sampled rates it
/// is the measured â_i of the simulator.
#[inline]
pub fn node_rate(alpha: &DMatrix<f64>, rates: &DMatrix<f64>, i: usize) -> f64 {
    let mut rate = 0.0;
    for j in 0..alpha.nrows() {
        if j == i {
            continue;
        }
        let out = alpha[(i, j)];
        if out != 0.0 {
            rate += out * rates[(i, j)];
        }
        if j >= 1 {
            let inc = alpha[(j, i)];
            if inc != 0.0 {
                rate -= inc * rates[(j, i)];
            }
        }
    }
    rate
}

/// ã_i of node `i ≥ 1` under `variance`: with [`Variance::Independent`] the sum of α² R̃
/// over every link touching `i`; with [`Variance::Reciprocal`] the two directions of a
/// robot–robot pair count as one term `(α_ij √R̃_ij − α_ji √R̃_ji)²`. A pair that carries
/// flow one way only gives the same term in both forms.
#[inline]
fn node_variance(alpha: &DMatrix<f64>, rvar: &DMatrix<f64>, variance: Variance, i: usize) -> f64 {
    let reciprocal = variance == Variance::Reciprocal;
    let mut var = 0.0;
    for j in 0..alpha.nrows() {
        if j == i {
            continue;
        }
        let out = alpha[(i, j)];
        let inc = if j >= 1 { alpha[(j, i)] } else { 0.0 };
        if reciprocal && out != 0.0 && inc != 0.0 {
            let d = out * rvar[(i, j)].sqrt() - inc * rvar[(j, i)].sqrt();
            var += d * d;
            continue;
        }
        if out != 0.0 {
            var += out * out * rvar[(i, j)];
        }
        if inc != 0.0 {
            var += inc * inc * rvar[(j, i)];
        }
    }
    var
}

/// (ā_i, ã_i) of node `i ≥ 1`.
#[inline]
fn node_moments(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    variance: Variance,
    i: usize,
) -> (f64, f64) {
    (
        node_rate(alpha, rbar, i),
        node_variance(alpha, rvar, variance, i),
    )
}

/// Per-node (ā_i, ã_i) of eq. (1) for a fixed α (entry 0 is 0).
///
/// `ā_i = Σ_j α_ij R̄_ij − Σ_{j≥1} α_ji R̄_ji`; with [`Variance::Independent`]
/// `ã_i = Σ_j α_ij² R̃_ij + Σ_{j≥1} α_ji² R̃_ji`, with [`Variance::Reciprocal`]
/// `ã_i = α_i0² R̃_i0 + Σ_{j≥1} (α_ij √R̃_ij − α_ji √R̃_ji)²`. Row 0 and the diagonal of α
/// are ignored.
///
/// # Panics
/// If the matrices are not square of one size (N+1) or a slice is not of length N+1.
pub fn end_to_end_moments(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    variance: Variance,
    abar: &mut [f64],
    avar: &mut [f64],
) {
    check_dims(alpha, rbar, rvar, &[abar.len(), avar.len()]);
    abar[0] = 0.0;
    avar[0] = 0.0;
    for i in 1..alpha.nrows() {
        let (m, v) = node_moments(alpha, rbar, rvar, variance, i);
        abar[i] = m;
        avar[i] = v;
    }
}

/// Per-node P[a_i ≥ a_i,min] = Φ((ā_i − a_i,min)/√ã_i) for a fixed α (entry 0 is 1).
///
/// A node with ã_i = 0 has a deterministic rate: its reliability is 1 if ā_i ≥ a_i,min
/// and 0 otherwise.
///
/// # Panics
/// If the matrices are not square of one size (N+1) or a slice is not of length N+1.
pub fn reliability(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    variance: Variance,
    a_min: &[f64],
    out: &mut [f64],
) {
    check_dims(alpha, rbar, rvar, &[a_min.len(), out.len()]);
    out[0] = 1.0;
    for i in 1..alpha.nrows() {
        let (m, v) = node_moments(alpha, rbar, rvar, variance, i);
        let gap = m - a_min[i];
        out[i] = if v > 0.0 {
            norm_cdf(gap / v.sqrt())
        } else if gap >= 0.0 {
            1.0
        } else {
            0.0
        };
    }
}

/// The robust margin of eq. (5) for a fixed α: `min_i (ā_i − a_i,min − κ √ã_i)` over the
/// robots, with `κ = Φ⁻¹(ε)` and ã_i in the form `variance`. It is the largest a_Δ that
/// α certifies, so methods that return different α compare on it. `+∞` when there are no
/// robots.
///
/// # Panics
/// If the matrices are not square of one size (N+1) or `a_min` is not of length N+1.
pub fn robust_margin(
    alpha: &DMatrix<f64>,
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    variance: Variance,
    a_min: &[f64],
    kappa: f64,
) -> f64 {
    check_dims(alpha, rbar, rvar, &[a_min.len()]);
    (1..alpha.nrows())
        .map(|i| {
            let (m, v) = node_moments(alpha, rbar, rvar, variance, i);
            m - a_min[i] - kappa * v.sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The robot pairs {i, j} (i, j ≥ 1) with a two-way flow in `alpha`: `α_ij > min` and
/// `α_ji > min`. Where there is none, both [`Variance`] forms give the same ã_i.
pub fn two_way_pairs(alpha: &DMatrix<f64>, min: f64) -> usize {
    let n1 = alpha.nrows().min(alpha.ncols());
    let mut pairs = 0;
    for i in 1..n1 {
        for j in i + 1..n1 {
            if alpha[(i, j)] > min && alpha[(j, i)] > min {
                pairs += 1;
            }
        }
    }
    pairs
}
