//! The stochastic point-to-point rate model (Sec. II-B, eq. 4).
//!
//! SKELETON: the radio helper owns this module and fills it in.

use nalgebra::DMatrix;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::world::Map;

/// How shadowing W depends on the obstacles a link crosses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ShadowingModel {
    /// The paper's: W = nlos_db when at least one obstacle, else 0.
    #[default]
    Binary,
    /// W = nlos_db × obstacles, capped at `shadowing_cap_db`.
    PerObstacle,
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
    /// Distances below this are clamped, metres. Default 0.1.
    pub min_distance_m: f64,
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
            min_distance_m: 0.1,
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
    /// E[P_R], dBm.
    pub mean_power_dbm: f64,
    /// R̄: mean rate over the fading.
    pub rate_mean: f64,
    /// R̃: rate variance over the fading.
    pub rate_var: f64,
}

/// The rate model with its precomputed moment table.
#[derive(Clone, Debug)]
pub struct RadioModel {
    params: RadioParams,
}

impl RadioModel {
    /// Builds the model and its moment table.
    pub fn new(params: RadioParams) -> Self {
        Self { params }
    }
    /// Parameters.
    pub fn params(&self) -> &RadioParams {
        &self.params
    }
    /// Mean received power L0 − 10 n log10(d) − W, dBm.
    pub fn mean_power_dbm(&self, distance_m: f64, obstacles: u32) -> f64 {
        let _ = (distance_m, obstacles);
        todo!("radio helper")
    }
    /// Supported rate at received power `power_dbm`.
    pub fn rate_of_power(&self, power_dbm: f64) -> f64 {
        let _ = power_dbm;
        todo!("radio helper")
    }
    /// (R̄, R̃) over the fading for a mean received power, from the table.
    pub fn moments(&self, mean_power_dbm: f64) -> (f64, f64) {
        let _ = mean_power_dbm;
        todo!("radio helper")
    }
    /// Prediction for the link a–b.
    pub fn link(&self, map: &Map, a: Point, b: Point) -> LinkStats {
        let _ = (map, a, b);
        todo!("radio helper")
    }
    /// Fills R̄ and R̃ ((N+1)×(N+1), node 0 = base) for `nodes`; diagonal 0.
    pub fn fill_matrices(
        &self,
        map: &Map,
        nodes: &[Point],
        rbar: &mut DMatrix<f64>,
        rvar: &mut DMatrix<f64>,
    ) {
        let _ = (map, nodes, rbar, rvar);
        todo!("radio helper")
    }
    /// Draws instantaneous rates R̂ (one fading draw per unordered pair; symmetric).
    pub fn sample_rates<R: Rng + ?Sized>(
        &self,
        map: &Map,
        nodes: &[Point],
        rng: &mut R,
        out: &mut DMatrix<f64>,
    ) {
        let _ = (map, nodes, rng, out);
        todo!("radio helper")
    }
}
