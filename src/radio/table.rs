//! The moments `R̄ = E[R]` and `R̃ = Var[R]` over the fading, tabulated against the mean SNR.
//!
//! With `P_R = P̄ − F`, `F ~ N(0, σ_F²)`, the rate `R = g(P_R − N0)` of a link depends on its
//! position only through the mean SNR `μ = P̄ − N0` (dB), so
//!
//! ```text
//! R̄(μ) = E[g(μ + σ Z)],   R̃(μ) = E[(g(μ + σ Z) − R̄(μ))²],   Z ~ N(0, 1)
//! ```
//!
//! (`F` is symmetric, so its sign does not matter). Both are computed by Gauss–Hermite
//! quadrature. Their derivatives come from the same nodes by Stein's lemma,
//! `d/dμ E[h(μ + σZ)] = E[h(μ + σZ) Z] / σ`, which gives
//! `R̄' = E[g Z]/σ` and `R̃' = E[(g − R̄)² Z]/σ` exactly (to quadrature), so the table
//! interpolates by cubic Hermite splines on exact values and slopes.
//!
//! The table is built once per model:
//! - the quadrature order doubles from 16 until two successive rules agree to
//!   [`RULE_AGREEMENT`] on a 1-dB grid over the whole range;
//! - the range runs from where the moments are within [`SATURATION_TOL`] of their
//!   low-SNR limits (`g(−∞)`, 0) to where they are within it of their high-SNR limits
//!   (`g(+∞)`, 0); outside it, lookups return the limits;
//! - the grid step halves from 0.5 dB until the largest error at the cell midpoints
//!   against direct quadrature is at most [`TARGET_ERROR`] (reported by
//!   [`MomentTable::max_midpoint_error`]).

use super::quadrature::NormalRule;
use super::rate::RateMap;

/// Moments beyond the table ends are within this of their limits.
pub const SATURATION_TOL: f64 = 1e-10;

/// The interpolation error the grid step is refined to (largest over cell midpoints).
pub const TARGET_ERROR: f64 = 1e-7;

/// Two successive quadrature rules must agree this well for the smaller to be used.
pub const RULE_AGREEMENT: f64 = 1e-12;

/// Below this fading deviation (dB), slopes come from finite differences, not Stein's
/// lemma, whose `1/σ` would amplify rounding.
const MIN_STEIN_SIGMA_DB: f64 = 1e-3;

/// Moments at one mean SNR, with their derivatives in dB⁻¹.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    /// `R̄`.
    pub mean: f64,
    /// `R̃`.
    pub var: f64,
    /// `dR̄/dμ`.
    pub dmean: f64,
    /// `dR̃/dμ`.
    pub dvar: f64,
}

/// Direct quadrature of the moments at mean SNR `mu_db`, fading deviation `sigma_db`.
pub fn quadrature_moments(
    rate: &dyn RateMap,
    rule: &NormalRule,
    sigma_db: f64,
    mu_db: f64,
) -> Moments {
    let (mean, var, gz, vz) = raw_moments(rate, rule, sigma_db, mu_db);
    if sigma_db >= MIN_STEIN_SIGMA_DB {
        return Moments {
            mean,
            var,
            dmean: gz / sigma_db,
            dvar: vz / sigma_db,
        };
    }
    // Central differences: error O(h²·g''') ≈ 1e-10, rounding ≈ 1e-16 / h ≈ 1e-11.
    let h = 1e-5;
    let (mp, vp, _, _) = raw_moments(rate, rule, sigma_db, mu_db + h);
    let (mm, vm, _, _) = raw_moments(rate, rule, sigma_db, mu_db - h);
    Moments {
        mean,
        var,
        dmean: (mp - mm) / (2.0 * h),
        dvar: (vp - vm) / (2.0 * h),
    }
}

/// `(E[g], E[(g − E g)²], E[g Z], E[(g − E g)² Z])`, two passes for an accurate variance.
fn raw_moments(
    rate: &dyn RateMap,
    rule: &NormalRule,
    sigma_db: f64,
    mu_db: f64,
) -> (f64, f64, f64, f64) {
    let mut mean = 0.0;
    let mut gz = 0.0;
    for (&z, &w) in rule.nodes().iter().zip(rule.weights()) {
        let g = rate.rate(mu_db + sigma_db * z);
        mean += w * g;
        gz += w * g * z;
    }
    let mut var = 0.0;
    let mut vz = 0.0;
    for (&z, &w) in rule.nodes().iter().zip(rule.weights()) {
        let e = rate.rate(mu_db + sigma_db * z) - mean;
        var += w * e * e;
        vz += w * e * e * z;
    }
    (mean, var.max(0.0), gz, vz)
}

/// One grid row: values and slopes scaled by the step, so interpolation needs no multiply.
#[derive(Clone, Copy, Debug, Default)]
struct Row {
    mean: f64,
    dmean_h: f64,
    var: f64,
    dvar_h: f64,
}

/// `R̄(μ)` and `R̃(μ)` on a uniform grid of mean SNR, interpolated by cubic Hermite splines.
#[derive(Clone, Debug)]
pub struct MomentTable {
    lo_db: f64,
    step_db: f64,
    inv_step: f64,
    /// `rows.len() − 1` as f64: lookups at `t ≥ last` saturate high.
    last: f64,
    rows: Vec<Row>,
    lo_limit: (f64, f64),
    hi_limit: (f64, f64),
    mean_range: (f64, f64),
    rule: NormalRule,
    max_midpoint_error: f64,
}

impl MomentTable {
    /// Builds the table for a rate map and a fading deviation `sigma_db ≥ 0`.
    pub fn build(rate: &dyn RateMap, sigma_db: f64) -> Self {
        let center = half_rate_snr(rate);
        // Limits snapped to exact 0 and 1 when that close, so dead links read exactly 0.
        let snap = |g: f64| match g {
            g if g.abs() < 1e-15 => 0.0,
            g if (1.0 - g).abs() < 1e-15 => 1.0,
            g => g,
        };
        let g_lo = snap(rate.rate(center - 5000.0));
        let g_hi = snap(rate.rate(center + 5000.0));

        // Saturated range with a provisional rule, refined below with the final one.
        let rule = choose_rule(rate, sigma_db, center - 100.0, center + 100.0);
        let lo_db = saturation_edge(rate, &rule, sigma_db, center, -1.0, g_lo);
        let hi_db = saturation_edge(rate, &rule, sigma_db, center, 1.0, g_hi);
        let rule = choose_rule(rate, sigma_db, lo_db, hi_db);

        let mut step_db = 0.5;
        loop {
            let table = Self::with_step(rate, &rule, sigma_db, lo_db, hi_db, step_db, (g_lo, g_hi));
            if table.max_midpoint_error <= TARGET_ERROR || step_db < 1.0 / 64.0 {
                return table;
            }
            step_db *= 0.5;
        }
    }

    fn with_step(
        rate: &dyn RateMap,
        rule: &NormalRule,
        sigma_db: f64,
        lo_db: f64,
        hi_db: f64,
        step_db: f64,
        (g_lo, g_hi): (f64, f64),
    ) -> Self {
        let cells = ((hi_db - lo_db) / step_db).ceil().max(1.0) as usize;
        let rows: Vec<Row> = (0..=cells)
            .map(|k| {
                let m = quadrature_moments(rate, rule, sigma_db, lo_db + k as f64 * step_db);
                Row {
                    mean: m.mean,
                    dmean_h: m.dmean * step_db,
                    var: m.var,
                    dvar_h: m.dvar * step_db,
                }
            })
            .collect();
        let mut table = Self {
            lo_db,
            step_db,
            inv_step: 1.0 / step_db,
            last: cells as f64,
            rows,
            lo_limit: (g_lo, 0.0),
            hi_limit: (g_hi, 0.0),
            mean_range: (g_lo.min(g_hi), g_lo.max(g_hi)),
            rule: rule.clone(),
            max_midpoint_error: 0.0,
        };
        let mut worst = 0.0_f64;
        for k in 0..cells {
            let mu = lo_db + (k as f64 + 0.5) * step_db;
            let exact = quadrature_moments(rate, rule, sigma_db, mu);
            let (m, v) = table.lookup(mu);
            worst = worst.max((m - exact.mean).abs()).max((v - exact.var).abs());
        }
        table.max_midpoint_error = worst;
        table
    }

    /// `(R̄, R̃)` at mean SNR `mu_db` (dB). NaN in, NaN out.
    #[inline]
    pub fn lookup(&self, mu_db: f64) -> (f64, f64) {
        let t = (mu_db - self.lo_db) * self.inv_step;
        if t.is_nan() {
            return (f64::NAN, f64::NAN);
        }
        if t <= 0.0 {
            return self.lo_limit;
        }
        if t >= self.last {
            return self.hi_limit;
        }
        // 0 < t < last, so k + 1 ≤ last is in range.
        let k = t as usize;
        let s = t - k as f64;
        let a = self.rows[k];
        let b = self.rows[k + 1];
        let s2 = s * s;
        let r = 1.0 - s;
        let r2 = r * r;
        let h00 = (1.0 + 2.0 * s) * r2;
        let h10 = s * r2;
        let h01 = s2 * (3.0 - 2.0 * s);
        let h11 = -s2 * r;
        let mean = h00 * a.mean + h10 * a.dmean_h + h01 * b.mean + h11 * b.dmean_h;
        let var = h00 * a.var + h10 * a.dvar_h + h01 * b.var + h11 * b.dvar_h;
        (
            mean.clamp(self.mean_range.0, self.mean_range.1),
            var.clamp(0.0, 0.25),
        )
    }

    /// Lowest mean SNR on the grid, dB; below it lookups return the low-SNR limits.
    pub fn lo_db(&self) -> f64 {
        self.lo_db
    }

    /// Highest mean SNR on the grid, dB; above it lookups return the high-SNR limits.
    pub fn hi_db(&self) -> f64 {
        self.lo_db + self.last * self.step_db
    }

    /// Grid step, dB.
    pub fn step_db(&self) -> f64 {
        self.step_db
    }

    /// Number of grid rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Always false: a table has at least two rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The quadrature rule the table was computed with.
    pub fn rule(&self) -> &NormalRule {
        &self.rule
    }

    /// Largest interpolation error of `R̄` or `R̃` at the cell midpoints, against direct
    /// quadrature, measured when the table was built.
    pub fn max_midpoint_error(&self) -> f64 {
        self.max_midpoint_error
    }
}

/// The SNR (dB) where `g = (g(−∞) + g(+∞)) / 2`, by bisection; the table is centred there.
fn half_rate_snr(rate: &dyn RateMap) -> f64 {
    let (mut lo, mut hi) = (-1000.0, 1000.0);
    let half = 0.5 * (rate.rate(lo) + rate.rate(hi));
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if rate.rate(mid) < half {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Walks from `center` in `direction` (±1) in 5-dB steps until the moments are within
/// [`SATURATION_TOL`] of `(limit, 0)`; gives up at 2000 dB.
fn saturation_edge(
    rate: &dyn RateMap,
    rule: &NormalRule,
    sigma_db: f64,
    center: f64,
    direction: f64,
    limit: f64,
) -> f64 {
    let mut mu = center;
    for _ in 0..400 {
        mu += direction * 5.0;
        let (m, v, _, _) = raw_moments(rate, rule, sigma_db, mu);
        if (m - limit).abs() <= SATURATION_TOL && v <= SATURATION_TOL {
            break;
        }
    }
    mu
}

/// The smallest Gauss–Hermite rule (16, 32, … 256 nodes) that agrees with the next to
/// [`RULE_AGREEMENT`] on a 1-dB grid over `[lo, hi]`; failing that, the smallest composite
/// Gauss–Legendre rule (64 … 4096 panels) that does.
fn choose_rule(rate: &dyn RateMap, sigma_db: f64, lo: f64, hi: f64) -> NormalRule {
    if sigma_db == 0.0 {
        return NormalRule::gauss_hermite(1);
    }
    let disagreement = |a: &NormalRule, b: &NormalRule| {
        let mut worst = 0.0_f64;
        let mut mu = lo;
        while mu <= hi {
            let (m1, v1, _, _) = raw_moments(rate, a, sigma_db, mu);
            let (m2, v2, _, _) = raw_moments(rate, b, sigma_db, mu);
            worst = worst.max((m1 - m2).abs()).max((v1 - v2).abs());
            mu += 1.0;
        }
        worst
    };
    let mut n = 16;
    let mut rule = NormalRule::gauss_hermite(n);
    while 2 * n <= NormalRule::MAX_HERMITE_NODES {
        let next = NormalRule::gauss_hermite(2 * n);
        if disagreement(&rule, &next) <= RULE_AGREEMENT {
            return rule;
        }
        n *= 2;
        rule = next;
    }
    let mut panels = 64;
    rule = NormalRule::composite_legendre(panels);
    while panels < 4096 {
        let next = NormalRule::composite_legendre(2 * panels);
        if disagreement(&rule, &next) <= RULE_AGREEMENT {
            return rule;
        }
        panels *= 2;
        rule = next;
    }
    rule
}

#[cfg(test)]
mod tests {
    use super::super::rate::RateModel;
    use super::*;

    #[test]
    fn table_matches_quadrature_off_grid() {
        for (rate, sigma) in [
            (RateModel::Erf, 32f64.sqrt()),
            (RateModel::Erf, 2.0),
            (RateModel::Oqpsk802154 { packet_bytes: 50 }, 32f64.sqrt()),
        ] {
            let table = MomentTable::build(&rate, sigma);
            let rule = table.rule();
            let mut worst = 0.0_f64;
            // An irrational step so the probes fall everywhere within the cells.
            let mut mu = table.lo_db() - 3.0;
            while mu < table.hi_db() + 3.0 {
                let exact = quadrature_moments(&rate, rule, sigma, mu);
                let (m, v) = table.lookup(mu);
                worst = worst.max((m - exact.mean).abs()).max((v - exact.var).abs());
                mu += 0.031_415_926;
            }
            eprintln!(
                "{rate:?} σ = {sigma:.3} dB: {}, {} rows, step {} dB, [{:.1}, {:.1}] dB, \
                 midpoint error {:.2e}, probe error {worst:.2e}",
                table.rule().kind(),
                table.len(),
                table.step_db(),
                table.lo_db(),
                table.hi_db(),
                table.max_midpoint_error()
            );
            assert!(worst <= 1e-6, "{rate:?}, σ = {sigma}: max error {worst:e}");
        }
    }

    #[test]
    fn stein_slopes_match_finite_differences() {
        let rate = RateModel::Erf;
        let rule = NormalRule::gauss_hermite(64);
        let sigma = 32f64.sqrt();
        for mu in [-30.0, -5.0, 0.0, 7.0, 20.0] {
            let m = quadrature_moments(&rate, &rule, sigma, mu);
            let h = 1e-4;
            let p = quadrature_moments(&rate, &rule, sigma, mu + h);
            let q = quadrature_moments(&rate, &rule, sigma, mu - h);
            assert!((m.dmean - (p.mean - q.mean) / (2.0 * h)).abs() < 1e-8);
            assert!((m.dvar - (p.var - q.var) / (2.0 * h)).abs() < 1e-8);
        }
    }

    #[test]
    fn lookup_saturates_and_propagates_nan() {
        let table = MomentTable::build(&RateModel::Erf, 32f64.sqrt());
        assert_eq!(table.lookup(table.lo_db() - 100.0), (0.0, 0.0));
        assert_eq!(table.lookup(table.hi_db() + 100.0), (1.0, 0.0));
        assert!(table.lookup(f64::NAN).0.is_nan());
        assert_eq!(table.lookup(f64::NEG_INFINITY), (0.0, 0.0));
        assert_eq!(table.lookup(f64::INFINITY), (1.0, 0.0));
    }

    #[test]
    fn zero_fading_table_is_the_rate_map() {
        let rate = RateModel::Erf;
        let table = MomentTable::build(&rate, 0.0);
        for mu in [-40.0, -3.3, 0.0, 2.5, 9.0] {
            let (m, v) = table.lookup(mu);
            assert!((m - rate.rate(mu)).abs() < 1e-6);
            assert!(v.abs() < 1e-9);
        }
    }
}
