//! The stochastic point-to-point rate model (Sec. II-B, eq. 4).
//!
//! The received power of the link from `x_i` to `x_j`, in dBm, is
//!
//! ```text
//! P_R(x_i, x_j) = L0 − 10 n log10(max(‖x_i − x_j‖, d_min)) − W(x_i, x_j) − F      (eq. 4)
//! ```
//!
//! - `L0` ([`RadioParams::l0_dbm`]): the power at 1 m; `n`
//!   ([`RadioParams::path_loss_exponent`]): the path-loss exponent. Distances below
//!   `d_min` ([`RadioParams::min_distance_m`], 0.1 m) are clamped, so coincident nodes get
//!   a finite power.
//! - `W`, shadowing, from the number `k` of obstacles the straight link crosses
//!   ([`LinkGeometry::obstacles_between`]): [`ShadowingModel::Binary`] (the paper's)
//!   `W = nlos_db` if `k ≥ 1`, else 0; or [`ShadowingModel::PerObstacle`]
//!   `W = min(k · nlos_db, shadowing_cap_db)`; or [`ShadowingModel::Table`], `W = w_k` from a
//!   table per obstacle count (the form the channel learner of the simulator fits).
//! - `F ~ N(0, σ_F²)`, fading, with `σ_F² =` [`RadioParams::fading_var_db2`].
//!
//! The paper's experimental values are the defaults: `L0 = −51 dBm`, `n = 2.1`,
//! `W = 7.6 dB` out of line of sight, `σ_F² = 32 dB²`.
//!
//! The supported rate is `R = g(P_R − N0)` for a rate map `g` of the SNR in dB
//! ([`rate`]): by default Fink's `R = erf(√(P_R / N0))`, powers in mW, `N0 =`
//! [`RadioParams::noise_dbm`]. The planner needs the mean `R̄_ij` and the variance `R̃_ij`
//! of `R` over the fading; they depend on the mean power `P̄ = E[P_R]` alone, so
//! [`RadioModel`] tabulates them once against `P̄` by Gauss–Hermite quadrature
//! ([`table`]) and interpolates with a stated error (at most [`table::TARGET_ERROR`] at
//! the cell midpoints, checked when the table is built).
//!
//! With the paper's parameters the table spans mean SNRs of −206 to +44 dB (501 rows at
//! 0.5 dB, 128-node Gauss–Hermite); its measured error against direct quadrature is
//! below 2e-8 for both moments (`tests/radio.rs` probes it off the grid). The 802.15.4
//! map, being steeper, is integrated by composite Gauss–Legendre instead (see
//! [`quadrature`]). Mean powers beyond the table give the saturated moments `(0, 0)` and
//! `(1, 0)`.
//!
//! [`RadioModel::fill_matrices`] builds the `(N+1) × (N+1)` matrices `R̄` and `R̃` of a
//! configuration `[x_0 .. x_N]` (node 0 is the operating center): symmetric, since the
//! channel is reciprocal, with a zero diagonal. [`RadioModel::sample_rates`] draws the
//! instantaneous rates `R̂_ij`, one fading draw per unordered pair.

pub mod quadrature;
pub mod rate;
pub mod table;

use std::sync::Arc;

use nalgebra::DMatrix;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::Point;

pub use rate::{RateMap, RateModel, RateModelKind};
pub use table::MomentTable;

/// How shadowing W depends on the obstacles a link crosses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ShadowingModel {
    /// The paper's: W = nlos_db when at least one obstacle, else 0.
    #[default]
    Binary,
    /// W = nlos_db × obstacles, capped at `shadowing_cap_db`.
    PerObstacle,
    /// W from `shadowing_table_db`: its k-th entry for a link through k obstacles, its last
    /// for more (a measured or learned loss per wall count).
    Table,
}

/// The `[radio]` table: eq. (4) and the rate map. Every key has the paper's default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadioParams {
    /// L0: received power at 1 m, dBm. Default −51.
    pub l0_dbm: f64,
    /// n: path-loss exponent. Default 2.1.
    pub path_loss_exponent: f64,
    /// Shadowing of a non-line-of-sight link, dB. Default 7.6.
    pub nlos_db: f64,
    /// σ_F²: variance of the Gaussian fading F, dB². Default 32.
    pub fading_var_db2: f64,
    /// N0: effective noise power of the rate map, dBm. Default −70.
    pub noise_dbm: f64,
    /// Shadowing model. Default `binary`.
    pub shadowing: ShadowingModel,
    /// Cap of W with `per_obstacle`, dB. Default 30.
    pub shadowing_cap_db: f64,
    /// W with `table`, dB: entry k − 1 for a link through k obstacles, the last entry for
    /// more. Default empty; `table` needs at least one entry.
    pub shadowing_table_db: Vec<f64>,
    /// Distances below this are clamped, metres. Default 0.1.
    pub min_distance_m: f64,
    /// The map from SNR to rate: `erf` (Fink's `erf(√(P_R/N0))`) or `oqpsk802154`
    /// (IEEE 802.15.4 packet delivery ratio). Default `erf`.
    pub rate_model: RateModelKind,
    /// Packet length of `oqpsk802154`, bytes (1..=65535). Default 50. Unused by `erf`.
    pub packet_bytes: u32,
}

impl Default for RadioParams {
    fn default() -> Self {
        Self {
            l0_dbm: -51.0,
            path_loss_exponent: 2.1,
            nlos_db: 7.6,
            fading_var_db2: 32.0,
            noise_dbm: -70.0,
            shadowing: ShadowingModel::Binary,
            shadowing_cap_db: 30.0,
            shadowing_table_db: Vec::new(),
            min_distance_m: 0.1,
            rate_model: RateModelKind::Erf,
            packet_bytes: 50,
        }
    }
}

/// A `[radio]` value out of its domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("radio.{key}: {problem}")]
pub struct RadioParamsError {
    /// The key, e.g. `fading_var_db2`.
    pub key: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl RadioParams {
    /// Checks every value's domain: finite numbers, `fading_var_db2`, `nlos_db`,
    /// `shadowing_cap_db` and `path_loss_exponent` ≥ 0, `min_distance_m` > 0 and
    /// `packet_bytes` in 1..=65535.
    pub fn validate(&self) -> Result<(), RadioParamsError> {
        let finite = [
            ("l0_dbm", self.l0_dbm),
            ("path_loss_exponent", self.path_loss_exponent),
            ("nlos_db", self.nlos_db),
            ("fading_var_db2", self.fading_var_db2),
            ("noise_dbm", self.noise_dbm),
            ("shadowing_cap_db", self.shadowing_cap_db),
            ("min_distance_m", self.min_distance_m),
        ];
        for (key, v) in finite {
            if !v.is_finite() {
                return Err(RadioParamsError {
                    key,
                    problem: format!("must be a finite number, got {v}"),
                });
            }
        }
        let nonneg = [
            ("path_loss_exponent", self.path_loss_exponent),
            ("nlos_db", self.nlos_db),
            ("fading_var_db2", self.fading_var_db2),
            ("shadowing_cap_db", self.shadowing_cap_db),
        ];
        for (key, v) in nonneg {
            if v < 0.0 {
                return Err(RadioParamsError {
                    key,
                    problem: format!("must be ≥ 0, got {v}"),
                });
            }
        }
        if let Some(w) = self
            .shadowing_table_db
            .iter()
            .find(|w| !(w.is_finite() && **w >= 0.0))
        {
            return Err(RadioParamsError {
                key: "shadowing_table_db",
                problem: format!("every entry must be a finite number ≥ 0, got {w}"),
            });
        }
        if self.shadowing == ShadowingModel::Table && self.shadowing_table_db.is_empty() {
            return Err(RadioParamsError {
                key: "shadowing_table_db",
                problem:
                    "shadowing = \"table\" needs at least one entry (dB for 1, 2, ... obstacles)"
                        .into(),
            });
        }
        if self.min_distance_m <= 0.0 {
            return Err(RadioParamsError {
                key: "min_distance_m",
                problem: format!("must be > 0, got {}", self.min_distance_m),
            });
        }
        if !(1..=65535).contains(&self.packet_bytes) {
            return Err(RadioParamsError {
                key: "packet_bytes",
                problem: format!("must be in 1..=65535, got {}", self.packet_bytes),
            });
        }
        Ok(())
    }

    /// The rate map these parameters select.
    pub fn rate_map(&self) -> RateModel {
        match self.rate_model {
            RateModelKind::Erf => RateModel::Erf,
            RateModelKind::Oqpsk802154 => RateModel::Oqpsk802154 {
                packet_bytes: self.packet_bytes,
            },
        }
    }

    /// σ_F, dB.
    pub fn fading_std_db(&self) -> f64 {
        self.fading_var_db2.sqrt()
    }

    /// Shadowing W for a link crossing `obstacles` obstacles, dB.
    #[inline]
    pub fn shadowing_db(&self, obstacles: u32) -> f64 {
        match self.shadowing {
            ShadowingModel::Binary if obstacles > 0 => self.nlos_db,
            ShadowingModel::Binary => 0.0,
            ShadowingModel::PerObstacle => {
                (f64::from(obstacles) * self.nlos_db).min(self.shadowing_cap_db)
            }
            ShadowingModel::Table => match obstacles {
                0 => 0.0,
                // An empty table is refused by `validate`; here it reads as no loss.
                k => {
                    let table = &self.shadowing_table_db;
                    let at = (k as usize).min(table.len()).saturating_sub(1);
                    table.get(at).copied().unwrap_or(0.0)
                }
            },
        }
    }
}

/// One link's prediction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LinkStats {
    /// Distance, metres.
    pub distance_m: f64,
    /// Obstacles crossed.
    pub obstacles: u32,
    /// E\[P_R\], dBm.
    pub mean_power_dbm: f64,
    /// R̄: mean rate over the fading.
    pub rate_mean: f64,
    /// R̃: rate variance over the fading.
    pub rate_var: f64,
}

/// What the radio needs from the map: the number of obstacles a straight link crosses.
///
/// [`crate::world::Map`] implements it; so does any `Fn(Point, Point) -> u32`, and [`FreeSpace`], which
/// lets the radio be tested, benchmarked and used by planners with their own caches
/// without a map.
pub trait LinkGeometry {
    /// Obstacles crossed by the segment a–b (0 = line of sight).
    fn obstacles_between(&self, a: Point, b: Point) -> u32;
}

impl<F: Fn(Point, Point) -> u32> LinkGeometry for F {
    #[inline]
    fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        self(a, b)
    }
}

/// Open space: every link is line of sight.
#[derive(Clone, Copy, Debug, Default)]
pub struct FreeSpace;

impl LinkGeometry for FreeSpace {
    #[inline]
    fn obstacles_between(&self, _a: Point, _b: Point) -> u32 {
        0
    }
}

/// The rate model with its precomputed moment table. Cloning is cheap (the table is
/// shared).
#[derive(Clone, Debug)]
pub struct RadioModel {
    params: RadioParams,
    rate: Arc<dyn RateMap>,
    table: Arc<MomentTable>,
    fading_std_db: f64,
    /// `(d_min)²`, m².
    min_d2: f64,
    /// `5 n`: `10 n log10 d = 5 n log10 d²`, which saves a square root per link.
    five_n: f64,
}

impl RadioModel {
    /// Builds the model and its moment table (a few milliseconds).
    ///
    /// # Panics
    /// If `params` fail [`RadioParams::validate`]; a validated `World` never does. Use
    /// [`RadioModel::try_new`] for unchecked input.
    pub fn new(params: RadioParams) -> Self {
        match Self::try_new(params) {
            Ok(model) => model,
            Err(err) => panic!("RadioModel::new on unvalidated parameters: {err}"),
        }
    }

    /// Builds the model, or reports the first invalid parameter.
    pub fn try_new(params: RadioParams) -> Result<Self, RadioParamsError> {
        params.validate()?;
        let rate = Arc::new(params.rate_map());
        Ok(Self::build(params, rate))
    }

    /// Builds the model with a custom rate map (`params.rate_model` is then ignored).
    pub fn with_rate_map(
        params: RadioParams,
        rate: Arc<dyn RateMap>,
    ) -> Result<Self, RadioParamsError> {
        params.validate()?;
        Ok(Self::build(params, rate))
    }

    fn build(params: RadioParams, rate: Arc<dyn RateMap>) -> Self {
        let fading_std_db = params.fading_std_db();
        let table = Arc::new(MomentTable::build(rate.as_ref(), fading_std_db));
        Self {
            min_d2: params.min_distance_m * params.min_distance_m,
            five_n: 5.0 * params.path_loss_exponent,
            params,
            rate,
            table,
            fading_std_db,
        }
    }

    /// Parameters.
    pub fn params(&self) -> &RadioParams {
        &self.params
    }

    /// The rate map in use.
    pub fn rate_map(&self) -> &dyn RateMap {
        self.rate.as_ref()
    }

    /// The moment table (its range, step and measured accuracy).
    pub fn table(&self) -> &MomentTable {
        &self.table
    }

    /// σ_F, dB.
    pub fn fading_std_db(&self) -> f64 {
        self.fading_std_db
    }

    /// Shadowing W for a link crossing `obstacles` obstacles, dB.
    #[inline]
    pub fn shadowing_db(&self, obstacles: u32) -> f64 {
        self.params.shadowing_db(obstacles)
    }

    /// Mean received power L0 − 10 n log10(max(d, d_min)) − W, dBm.
    #[inline]
    pub fn mean_power_dbm(&self, distance_m: f64, obstacles: u32) -> f64 {
        self.mean_power_dbm_d2(distance_m * distance_m, obstacles)
    }

    /// [`RadioModel::mean_power_dbm`] from the squared distance, m².
    #[inline]
    pub fn mean_power_dbm_d2(&self, distance2_m2: f64, obstacles: u32) -> f64 {
        self.params.l0_dbm
            - self.five_n * distance2_m2.max(self.min_d2).log10()
            - self.shadowing_db(obstacles)
    }

    /// Mean received power of the link a–b, dBm.
    pub fn link_mean_power_dbm<G: LinkGeometry + ?Sized>(
        &self,
        geometry: &G,
        a: Point,
        b: Point,
    ) -> f64 {
        let k = geometry.obstacles_between(a, b);
        self.mean_power_dbm_d2((b - a).norm_squared(), k)
    }

    /// Supported rate at received power `power_dbm`: `g(power_dbm − N0)`.
    #[inline]
    pub fn rate_of_power(&self, power_dbm: f64) -> f64 {
        self.rate.rate(power_dbm - self.params.noise_dbm)
    }

    /// (R̄, R̃) over the fading for a mean received power, from the table.
    #[inline]
    pub fn moments(&self, mean_power_dbm: f64) -> (f64, f64) {
        self.table.lookup(mean_power_dbm - self.params.noise_dbm)
    }

    /// (R̄, R̃) by direct quadrature with the table's rule, bypassing the table: the
    /// reference the table is checked against.
    pub fn moments_by_quadrature(&self, mean_power_dbm: f64) -> (f64, f64) {
        self.moments_by_rule(mean_power_dbm, self.table.rule())
    }

    /// (R̄, R̃) by direct quadrature with a given rule (for convergence studies).
    pub fn moments_by_rule(
        &self,
        mean_power_dbm: f64,
        rule: &quadrature::NormalRule,
    ) -> (f64, f64) {
        let m = table::quadrature_moments(
            self.rate.as_ref(),
            rule,
            self.fading_std_db,
            mean_power_dbm - self.params.noise_dbm,
        );
        (m.mean, m.var)
    }

    /// Prediction for a link of a given length and obstacle count.
    pub fn link_stats(&self, distance_m: f64, obstacles: u32) -> LinkStats {
        let mean_power_dbm = self.mean_power_dbm(distance_m, obstacles);
        let (rate_mean, rate_var) = self.moments(mean_power_dbm);
        LinkStats {
            distance_m,
            obstacles,
            mean_power_dbm,
            rate_mean,
            rate_var,
        }
    }

    /// Prediction for the link a–b in `geometry` (a [`crate::world::Map`], or any
    /// [`LinkGeometry`]).
    pub fn link<G: LinkGeometry + ?Sized>(&self, geometry: &G, a: Point, b: Point) -> LinkStats {
        self.link_stats((b - a).norm(), geometry.obstacles_between(a, b))
    }

    /// Fills R̄ and R̃ ((N+1)×(N+1), node 0 = base) for `nodes` in `geometry`; diagonal 0.
    /// Allocates only when a matrix is not already `nodes.len()` square.
    pub fn fill_matrices<G: LinkGeometry + ?Sized>(
        &self,
        geometry: &G,
        nodes: &[Point],
        rbar: &mut DMatrix<f64>,
        rvar: &mut DMatrix<f64>,
    ) {
        let n = nodes.len();
        ensure_square(rbar, n);
        ensure_square(rvar, n);
        // Column-major slices: entry (i, j) is at i + j n.
        let (bar, var) = (rbar.as_mut_slice(), rvar.as_mut_slice());
        for (j, &xj) in nodes.iter().enumerate() {
            bar[j + j * n] = 0.0;
            var[j + j * n] = 0.0;
            for (i, &xi) in nodes[..j].iter().enumerate() {
                let (m, v) = self.pair_moments(geometry, xi, xj);
                bar[i + j * n] = m;
                bar[j + i * n] = m;
                var[i + j * n] = v;
                var[j + i * n] = v;
            }
        }
    }

    /// Recomputes row and column `k` of R̄ and R̃ after node `k` moved: `O(N)` links
    /// instead of `O(N²)`. Falls back to a full fill when the matrices are not
    /// `nodes.len()` square.
    ///
    /// # Panics
    /// If `k >= nodes.len()`.
    pub fn update_node_in<G: LinkGeometry + ?Sized>(
        &self,
        geometry: &G,
        nodes: &[Point],
        k: usize,
        rbar: &mut DMatrix<f64>,
        rvar: &mut DMatrix<f64>,
    ) {
        let n = nodes.len();
        assert!(k < n, "node {k} out of range for {n} nodes");
        if rbar.shape() != (n, n) || rvar.shape() != (n, n) {
            self.fill_matrices(geometry, nodes, rbar, rvar);
            return;
        }
        for i in 0..n {
            let (m, v) = if i == k {
                (0.0, 0.0)
            } else {
                self.pair_moments(geometry, nodes[i], nodes[k])
            };
            rbar[(i, k)] = m;
            rbar[(k, i)] = m;
            rvar[(i, k)] = v;
            rvar[(k, i)] = v;
        }
    }

    #[inline]
    fn pair_moments<G: LinkGeometry + ?Sized>(
        &self,
        geometry: &G,
        a: Point,
        b: Point,
    ) -> (f64, f64) {
        self.moments_d2((b - a).norm_squared(), geometry.obstacles_between(a, b))
    }

    /// (R̄, R̃) of a link of squared length `distance2_m2` crossing `obstacles`: the
    /// entries [`fill_matrices`](Self::fill_matrices) writes.
    #[inline]
    pub fn moments_d2(&self, distance2_m2: f64, obstacles: u32) -> (f64, f64) {
        self.moments(self.mean_power_dbm_d2(distance2_m2, obstacles))
    }

    /// Fills the matrix of mean received powers `P̄_ij` (dBm; diagonal +∞, a node does not
    /// receive from itself). The simulator adds its own shadowing and fading to these.
    pub fn fill_mean_power_in<G: LinkGeometry + ?Sized>(
        &self,
        geometry: &G,
        nodes: &[Point],
        out: &mut DMatrix<f64>,
    ) {
        let n = nodes.len();
        ensure_square(out, n);
        for j in 0..n {
            out[(j, j)] = f64::INFINITY;
            for i in 0..j {
                let p = self.link_mean_power_dbm(geometry, nodes[i], nodes[j]);
                out[(i, j)] = p;
                out[(j, i)] = p;
            }
        }
    }

    /// Draws instantaneous rates R̂ in `geometry` (one fading draw per unordered pair;
    /// symmetric). The draws are taken in the
    /// order (0,1), (0,2), (1,2), (0,3), … (column by column, upper triangle), so a seed
    /// fixes the result.
    pub fn sample_rates<G: LinkGeometry + ?Sized, R: Rng + ?Sized>(
        &self,
        geometry: &G,
        nodes: &[Point],
        rng: &mut R,
        out: &mut DMatrix<f64>,
    ) {
        let n = nodes.len();
        ensure_square(out, n);
        for j in 0..n {
            out[(j, j)] = 0.0;
            for i in 0..j {
                let p = self.link_mean_power_dbm(geometry, nodes[i], nodes[j]);
                let r = self.sample_rate(p, rng);
                out[(i, j)] = r;
                out[(j, i)] = r;
            }
        }
    }

    /// Draws instantaneous rates from a matrix of mean powers (as filled by
    /// [`RadioModel::fill_mean_power_in`]); same draw order as
    /// [`RadioModel::sample_rates`]. Reuse one power matrix for many samples of a
    /// fixed configuration.
    pub fn sample_rates_from_power<R: Rng + ?Sized>(
        &self,
        mean_power_dbm: &DMatrix<f64>,
        rng: &mut R,
        out: &mut DMatrix<f64>,
    ) {
        let n = mean_power_dbm.nrows().min(mean_power_dbm.ncols());
        ensure_square(out, n);
        for j in 0..n {
            out[(j, j)] = 0.0;
            for i in 0..j {
                let r = self.sample_rate(mean_power_dbm[(i, j)], rng);
                out[(i, j)] = r;
                out[(j, i)] = r;
            }
        }
    }

    /// One draw of `R = g(P̄ − F − N0)`, `F ~ N(0, σ_F²)`.
    #[inline]
    pub fn sample_rate<R: Rng + ?Sized>(&self, mean_power_dbm: f64, rng: &mut R) -> f64 {
        let z: f64 = StandardNormal.sample(rng);
        self.rate_of_power(mean_power_dbm - self.fading_std_db * z)
    }
}

/// Makes `m` an `n × n` matrix, reallocating only when its shape differs.
#[inline]
fn ensure_square(m: &mut DMatrix<f64>, n: usize) {
    if m.shape() != (n, n) {
        *m = DMatrix::zeros(n, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_power_follows_eq_4() {
        let model = RadioModel::new(RadioParams::default());
        assert_eq!(model.mean_power_dbm(1.0, 0), -51.0);
        assert!((model.mean_power_dbm(10.0, 0) - (-51.0 - 21.0)).abs() < 1e-12);
        assert!((model.mean_power_dbm(10.0, 3) - (-51.0 - 21.0 - 7.6)).abs() < 1e-12);
        // Clamped below d_min = 0.1 m: −51 + 21 = −30.
        assert!((model.mean_power_dbm(0.0, 0) - (-30.0)).abs() < 1e-12);
        assert_eq!(model.mean_power_dbm(0.01, 0), model.mean_power_dbm(0.1, 0));
    }

    #[test]
    fn per_obstacle_shadowing_is_capped() {
        let model = RadioModel::new(RadioParams {
            shadowing: ShadowingModel::PerObstacle,
            ..RadioParams::default()
        });
        assert_eq!(model.shadowing_db(0), 0.0);
        assert!((model.shadowing_db(2) - 15.2).abs() < 1e-12);
        assert_eq!(model.shadowing_db(10), 30.0);
    }

    #[test]
    fn validate_rejects_bad_values() {
        let bad = RadioParams {
            fading_var_db2: -1.0,
            ..RadioParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "fading_var_db2");
        let bad = RadioParams {
            min_distance_m: 0.0,
            ..RadioParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "min_distance_m");
        let bad = RadioParams {
            l0_dbm: f64::NAN,
            ..RadioParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "l0_dbm");
        assert!(RadioModel::try_new(bad).is_err());
    }

    #[test]
    fn params_parse_from_toml_with_defaults() {
        let p: RadioParams =
            toml::from_str("nlos_db = 9.0\nrate_model = \"oqpsk802154\"\npacket_bytes = 20")
                .unwrap();
        assert_eq!(p.nlos_db, 9.0);
        assert_eq!(p.l0_dbm, -51.0);
        assert_eq!(p.rate_map(), RateModel::Oqpsk802154 { packet_bytes: 20 });
        assert!(toml::from_str::<RadioParams>("nlos = 9.0").is_err());
    }
}
