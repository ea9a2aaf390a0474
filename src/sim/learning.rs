//! Learning the channel from what the radios measure: a Bayesian fit of eq. (4) to the
//! received powers of every link, and the corrected radio model the planner re-plans with.
//!
//! # Measurements
//!
//! At every channel sample each radio reports, per link `{i, j}`, the received power it
//! measured (RSSI): the truth power `P̂_ij` of the sample plus Gaussian noise of standard
//! deviation `rssi_noise_db`, rounded to `rssi_step_db`. A sample whose power is below
//! `sensitivity_dbm` delivers no packet and so no RSSI: it is *censored*, and the learner
//! knows only that the power was below the floor. The team knows its positions and its
//! map, so each measurement comes with the link's length `d` and the number `k` of
//! obstacles it crosses.
//!
//! # Model
//!
//! Eq. (4) is linear in its parameters once the obstacle loss is written per wall count:
//!
//! ```text
//! y = L0 − n · 10 log10(max(d, d_min)) − Σ_k W_k [k obstacles] + e,   e ~ N(0, σ²)
//! ```
//!
//! with `θ = (L0, n, W_1, W_2, W_3, W_4+)` (four or more walls share one loss) and
//! `σ² = σ_F² + σ_RSSI² + q²/12`, the fading, the radio's noise and its rounding. The
//! prior is the planner's model: θ is Gaussian around the `[radio]` values (W_k =
//! the model's shadowing of `k` obstacles) with the stated standard deviations, and σ_F²
//! is the model's with the weight of `prior_fading_samples` samples. The posterior of θ is
//! the ridge (recursive least squares) solution of the normal equations, which are kept
//! as sufficient statistics, so every sample costs O(p²) whatever the mission's length:
//! where data is scarce (a wall count never seen) the estimate stays at eq. (4) as the
//! model writes it, and where it is rich it follows the data. A censored sample enters by
//! its conditional moments under the current estimate, `E[y | y < floor]` and
//! `Var[y | y < floor]` (one EM step per sample), so that a weak link's missing packets
//! pull its estimate down instead of leaving only the strong draws that got through.
//!
//! The corrected model is [`RadioParams`] with the estimated `L0`, `n`, a
//! [`ShadowingModel::Table`] of the `W_k`, and `σ_F²` plus the mean posterior variance
//! of a link's predicted power (the parameters' own uncertainty, as extra fading): the
//! planner uses it through the same radio model as any other, so it does not change.
//!
//! # When the model changes
//!
//! The learner says the model in use *departs* from the data when, with at least
//! `min_samples` measurements, the estimate moves some class of link (line of sight, or
//! one wall count, with at least `min_samples / 10` measurements of its own) by more than
//! `change_db` plus three posterior standard deviations of that class's mean power, in
//! RMS over the class's measurements, or σ_F by more than `change_db`. Both material and
//! significant: with thousands of samples a tenth of a dB is significant and changes
//! nothing that matters, and with a few a large change can be noise.
//!
//! # Beyond the paper
//!
//! The paper fits eq. (4) offline, once. Here the fit runs online during the mission; its
//! limits are the model's: it learns a wall-count loss, a path-loss law and a global
//! fading variance, not where in the building a link is shadowed (spatially correlated
//! shadowing shows up as extra variance), and temporally correlated fading makes its
//! posterior narrower than it should be (its mean stays unbiased).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::radio::{RadioParams, ShadowingModel};
use crate::stats::{norm_cdf, norm_pdf};

/// Wall counts with a loss of their own; more walls share the last one.
pub const WALL_BINS: usize = 4;
/// Parameters: L0, n and one loss per wall bin.
const P: usize = 2 + WALL_BINS;
/// Link classes: line of sight and each wall bin.
const CLASSES: usize = 1 + WALL_BINS;

type Vector = SVector<f64, P>;
type Matrix = SMatrix<f64, P, P>;

/// The `[sim.learning]` table.
///
/// ```toml
/// [sim.learning]
/// enabled = false
/// rssi_noise_db = 2.0
/// rssi_step_db = 1.0
/// sensitivity_dbm = -100.0
/// prior_l0_std_db = 3.0
/// prior_exponent_std = 0.3
/// prior_wall_std_db = 6.0
/// prior_fading_samples = 200
/// min_samples = 200
/// change_db = 1.0
/// max_updates = 5
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearningSettings {
    /// Learn the channel online and re-plan with the corrected model. Default false.
    pub enabled: bool,
    /// Standard deviation of a radio's RSSI reading, dB. Default 2.
    pub rssi_noise_db: f64,
    /// Resolution of the RSSI reading, dB (0: exact). Default 1.
    pub rssi_step_db: f64,
    /// Received power below which no packet arrives (no reading), dBm. Default −100.
    pub sensitivity_dbm: f64,
    /// Prior standard deviation of L0, dB. Default 3.
    pub prior_l0_std_db: f64,
    /// Prior standard deviation of the path-loss exponent n. Default 0.3.
    pub prior_exponent_std: f64,
    /// Prior standard deviation of each wall count's loss W_k, dB. Default 6.
    pub prior_wall_std_db: f64,
    /// Weight of the model's σ_F², in samples. Default 200.
    pub prior_fading_samples: f64,
    /// Measurements before the learner may depart from the model in use. Default 200.
    pub min_samples: u64,
    /// A change of a link class's mean power (RMS) or of σ_F that counts, dB. Default 1.
    pub change_db: f64,
    /// Corrected models adopted per mission at most. Default 5.
    pub max_updates: usize,
}

impl Default for LearningSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            rssi_noise_db: 2.0,
            rssi_step_db: 1.0,
            sensitivity_dbm: -100.0,
            prior_l0_std_db: 3.0,
            prior_exponent_std: 0.3,
            prior_wall_std_db: 6.0,
            prior_fading_samples: 200.0,
            min_samples: 200,
            change_db: 1.0,
            max_updates: 5,
        }
    }
}

impl LearningSettings {
    /// The first key out of its domain, and why.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        let positive = [
            ("learning.prior_l0_std_db", self.prior_l0_std_db),
            ("learning.prior_exponent_std", self.prior_exponent_std),
            ("learning.prior_wall_std_db", self.prior_wall_std_db),
            ("learning.change_db", self.change_db),
        ];
        let nonneg = [
            ("learning.rssi_noise_db", self.rssi_noise_db),
            ("learning.rssi_step_db", self.rssi_step_db),
            ("learning.prior_fading_samples", self.prior_fading_samples),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Some((key, format!("must be positive, got {v}")));
            }
        }
        for (key, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Some((key, format!("must be non-negative, got {v}")));
            }
        }
        if !self.sensitivity_dbm.is_finite() {
            return Some((
                "learning.sensitivity_dbm",
                format!("must be a finite number, got {}", self.sensitivity_dbm),
            ));
        }
        None
    }

    /// Variance the radio adds to a reading: its noise and its rounding, dB².
    fn reading_var_db2(&self) -> f64 {
        self.rssi_noise_db.powi(2) + self.rssi_step_db.powi(2) / 12.0
    }
}

/// The learner's current fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelEstimate {
    /// L0, dBm.
    pub l0_dbm: f64,
    /// n.
    pub path_loss_exponent: f64,
    /// W_1 .. W_4+, dB.
    pub wall_loss_db: [f64; WALL_BINS],
    /// σ_F², dB².
    pub fading_var_db2: f64,
    /// Mean posterior variance of a measured link's predicted power, dB².
    pub parameter_var_db2: f64,
    /// Measurements used (censored included).
    pub samples: u64,
    /// Of those, readings below the sensitivity (no packet).
    pub censored: u64,
}

/// One corrected model a mission took up.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelUpdate {
    /// Simulated time, seconds.
    pub t_secs: f64,
    /// The waypoint being flown (1-based).
    pub waypoint: usize,
    /// The rest of the plan being flown held under the new model (no re-plan needed).
    pub plan_holds: bool,
    /// The fit that became the planner's model.
    pub estimate: ChannelEstimate,
}

/// The report's `learning` object: every model the mission took up, and the final fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LearningReport {
    /// The corrected models, in order.
    pub updates: Vec<ModelUpdate>,
    /// The fit at the end of the mission.
    pub estimate: ChannelEstimate,
}

/// The online fit of eq. (4) to the team's RSSI readings.
#[derive(Clone, Debug)]
pub struct ChannelLearner {
    settings: LearningSettings,
    model: RadioParams,
    prior_mean: Vector,
    prior_precision: Vector,
    prior_fading_var: f64,
    /// Σ φφᵀ, Σ φ y, Σ y² per link class.
    gram: [Matrix; CLASSES],
    moment: [Vector; CLASSES],
    squares: [f64; CLASSES],
    counts: [u64; CLASSES],
    censored: u64,
    theta: Vector,
    fading_var: f64,
    covariance: Matrix,
}

/// The class of a link through `k` obstacles: 0 for line of sight, else its wall bin.
fn class_of(k: u32) -> usize {
    (k as usize).min(WALL_BINS)
}

/// θ of `model`: its L0, n and shadowing of 1, 2, 3 and 4 obstacles.
fn parameters_of(model: &RadioParams) -> Vector {
    let mut theta = Vector::zeros();
    theta[0] = model.l0_dbm;
    theta[1] = model.path_loss_exponent;
    for b in 0..WALL_BINS {
        theta[2 + b] = model.shadowing_db(b as u32 + 1);
    }
    theta
}

/// φ(d, k): the regressors of eq. (4) in the parameters θ.
fn features(distance_m: f64, obstacles: u32, min_distance_m: f64) -> Vector {
    let mut phi = Vector::zeros();
    phi[0] = 1.0;
    phi[1] = -10.0 * distance_m.max(min_distance_m).log10();
    let c = class_of(obstacles);
    if c > 0 {
        phi[1 + c] = -1.0;
    }
    phi
}

impl ChannelLearner {
    /// A learner whose prior is `model` (the planner's `[radio]`).
    pub fn new(model: &RadioParams, settings: &LearningSettings) -> Self {
        let prior_mean = parameters_of(model);
        let mut prior_precision = Vector::from_element(settings.prior_wall_std_db.powi(-2));
        prior_precision[0] = settings.prior_l0_std_db.powi(-2);
        prior_precision[1] = settings.prior_exponent_std.powi(-2);
        let covariance = Matrix::from_diagonal(&prior_precision.map(|p| 1.0 / p));
        Self {
            settings: settings.clone(),
            model: model.clone(),
            prior_mean,
            prior_precision,
            prior_fading_var: model.fading_var_db2,
            gram: [Matrix::zeros(); CLASSES],
            moment: [Vector::zeros(); CLASSES],
            squares: [0.0; CLASSES],
            counts: [0; CLASSES],
            censored: 0,
            theta: prior_mean,
            fading_var: model.fading_var_db2,
            covariance,
        }
    }

    /// Variance of one reading about the fit: fading plus the radio's own, dB².
    fn reading_var(&self) -> f64 {
        self.fading_var + self.settings.reading_var_db2()
    }

    /// Adds one reading of a link of length `distance_m` through `obstacles` obstacles:
    /// `Some(rssi)` in dBm, or `None` when no packet arrived (below the sensitivity).
    pub fn observe(&mut self, distance_m: f64, obstacles: u32, rssi_dbm: Option<f64>) {
        let phi = features(distance_m, obstacles, self.model.min_distance_m);
        let (y, y2) = match rssi_dbm {
            Some(y) => (y, y * y),
            None => {
                self.censored += 1;
                self.below_floor(&phi)
            }
        };
        let c = class_of(obstacles);
        self.gram[c] += phi * phi.transpose();
        self.moment[c] += phi * y;
        self.squares[c] += y2;
        self.counts[c] += 1;
    }

    /// E[y | y < floor] and E[y² | y < floor] under the current fit.
    fn below_floor(&self, phi: &Vector) -> (f64, f64) {
        let mu = self.theta.dot(phi);
        let sigma = self.reading_var().sqrt();
        let floor = self.settings.sensitivity_dbm;
        let a = (floor - mu) / sigma;
        let mass = norm_cdf(a);
        if mass < 1e-12 {
            // The fit puts no mass below the floor: the reading was at most the floor.
            return (floor, floor * floor);
        }
        let lambda = norm_pdf(a) / mass;
        let mean = mu - sigma * lambda;
        let var = sigma * sigma * (1.0 - a * lambda - lambda * lambda).max(0.0);
        (mean, var + mean * mean)
    }

    /// Refits θ and σ_F² to the readings so far (two fixed-point rounds of the posterior
    /// mean given σ² and σ² given the residuals).
    pub fn refit(&mut self) {
        let (gram, moment, squares, m) = self.totals();
        let prior = Matrix::from_diagonal(&self.prior_precision);
        let prior_b = self.prior_precision.component_mul(&self.prior_mean);
        for _ in 0..2 {
            let s2 = self.reading_var();
            let a = prior + gram / s2;
            let Some(cov) = a.try_inverse() else {
                return;
            };
            self.theta = cov * (prior_b + moment / s2);
            self.covariance = cov;
            let rss = (squares - 2.0 * self.theta.dot(&moment)
                + (self.theta.transpose() * gram * self.theta)[0])
                .max(0.0);
            let nu = self.settings.prior_fading_samples;
            let reading = self.settings.reading_var_db2();
            let total = (nu * (self.prior_fading_var + reading) + rss) / (nu + m).max(1.0);
            self.fading_var = (total - reading).max(0.0);
        }
    }

    /// The sufficient statistics over every class: Σ φφᵀ, Σ φ y, Σ y², count.
    fn totals(&self) -> (Matrix, Vector, f64, f64) {
        let gram = self.gram.iter().sum();
        let moment = self.moment.iter().sum();
        let squares = self.squares.iter().sum();
        let m = self.counts.iter().sum::<u64>() as f64;
        (gram, moment, squares, m)
    }

    /// The current fit.
    pub fn estimate(&self) -> ChannelEstimate {
        let mut wall_loss_db = [0.0; WALL_BINS];
        for (b, w) in wall_loss_db.iter_mut().enumerate() {
            *w = self.theta[2 + b];
        }
        ChannelEstimate {
            l0_dbm: self.theta[0],
            path_loss_exponent: self.theta[1],
            wall_loss_db,
            fading_var_db2: self.fading_var,
            parameter_var_db2: self.parameter_var(),
            samples: self.counts.iter().sum(),
            censored: self.censored,
        }
    }

    /// Mean over the readings of φᵀ Σ_θ φ: how uncertain a measured link's mean is, dB².
    fn parameter_var(&self) -> f64 {
        let (gram, _, _, m) = self.totals();
        if m == 0.0 {
            return 0.0;
        }
        (self.covariance.component_mul(&gram)).sum() / m
    }

    /// The corrected model: `[radio]` with the fitted L0, n, wall losses (a table,
    /// non-negative) and σ_F² widened by the parameters' uncertainty.
    pub fn corrected(&self) -> RadioParams {
        let e = self.estimate();
        let mut params = self.model.clone();
        params.l0_dbm = e.l0_dbm;
        params.path_loss_exponent = e.path_loss_exponent.max(0.0);
        params.shadowing = ShadowingModel::Table;
        params.shadowing_table_db = e.wall_loss_db.iter().map(|w| w.max(0.0)).collect();
        params.fading_var_db2 = e.fading_var_db2 + e.parameter_var_db2;
        params
    }

    /// Whether the fit departs from `in_use` by a material amount (module doc): the RMS
    /// change of a class's mean power over its readings, or of σ_F, above `change_db`.
    pub fn departs(&self, in_use: &RadioParams) -> bool {
        let total: u64 = self.counts.iter().sum();
        if total < self.settings.min_samples {
            return false;
        }
        let delta = self.theta - parameters_of(in_use);
        let limit = self.settings.change_db;
        let per_class = (self.settings.min_samples / 10).max(1);
        let moved = (0..CLASSES).any(|c| {
            let m = self.counts[c] as f64;
            self.counts[c] >= per_class && {
                let gram = &self.gram[c];
                let change = ((delta.transpose() * gram * delta)[0] / m).max(0.0).sqrt();
                let spread = (self.covariance.component_mul(gram).sum() / m)
                    .max(0.0)
                    .sqrt();
                change > limit + 3.0 * spread
            }
        });
        let fitted = self.fading_var + self.parameter_var();
        let fading = (fitted.sqrt() - in_use.fading_var_db2.sqrt()).abs();
        moved || fading > limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radio::RadioModel;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    /// Readings of a truth with per-wall loss, drawn over lengths 1-40 m and 0-5 walls.
    fn feed(learner: &mut ChannelLearner, truth: &RadioModel, count: usize, seed: u64) {
        let settings = LearningSettings::default();
        let mut rng = StdRng::seed_from_u64(seed);
        let sigma_f = truth.fading_std_db();
        for _ in 0..count {
            let d = rng.random_range(1.0..40.0);
            let k = rng.random_range(0..6u32);
            let z: f64 = rng.sample(StandardNormal);
            let e: f64 = rng.sample(StandardNormal);
            let power = truth.mean_power_dbm(d, k) - sigma_f * z;
            let reading = power + settings.rssi_noise_db * e;
            let rounded = (reading / settings.rssi_step_db).round() * settings.rssi_step_db;
            let rssi = (power >= settings.sensitivity_dbm).then_some(rounded);
            learner.observe(d, k, rssi);
            // As the simulator does: one refit per sample of a team's 15 links.
            if learner.counts.iter().sum::<u64>() % 15 == 0 {
                learner.refit();
            }
        }
        learner.refit();
    }

    fn per_wall_truth() -> RadioModel {
        RadioModel::new(RadioParams {
            l0_dbm: -48.0,
            path_loss_exponent: 2.4,
            shadowing: ShadowingModel::PerObstacle,
            fading_var_db2: 20.0,
            ..RadioParams::default()
        })
    }

    #[test]
    fn the_fit_converges_to_a_known_truth() {
        let model = RadioParams::default();
        let mut learner = ChannelLearner::new(&model, &LearningSettings::default());
        let truth = per_wall_truth();
        feed(&mut learner, &truth, 40_000, 7);
        let e = learner.estimate();
        assert!((e.l0_dbm + 48.0).abs() < 0.5, "L0 {}", e.l0_dbm);
        assert!(
            (e.path_loss_exponent - 2.4).abs() < 0.05,
            "n {}",
            e.path_loss_exponent
        );
        // Truth W_k = min(7.6 k, 30): 7.6, 15.2, 22.8, then 30 and 30 (k = 4, 5).
        for (b, want) in [7.6, 15.2, 22.8, 30.0].iter().enumerate() {
            let got = e.wall_loss_db[b];
            assert!((got - want).abs() < 1.0, "W_{} = {got}, want {want}", b + 1);
        }
        assert!(
            (e.fading_var_db2 - 20.0).abs() < 2.0,
            "σ_F² {}",
            e.fading_var_db2
        );
        assert!(
            e.censored > 0,
            "the weakest links fall below the sensitivity"
        );
        assert!(learner.departs(&model));
        let corrected = learner.corrected();
        assert!(RadioModel::try_new(corrected.clone()).is_ok());
        assert!(!learner.departs(&corrected));
    }

    #[test]
    fn with_the_model_as_truth_the_fit_stays_at_the_model() {
        let model = RadioParams::default();
        let mut learner = ChannelLearner::new(&model, &LearningSettings::default());
        feed(&mut learner, &RadioModel::new(model.clone()), 5_000, 11);
        let e = learner.estimate();
        assert!((e.l0_dbm - model.l0_dbm).abs() < 1.0, "L0 {}", e.l0_dbm);
        assert!((e.fading_var_db2 - model.fading_var_db2).abs() < 4.0);
        assert!(!learner.departs(&model), "{e:?}");
    }

    #[test]
    fn without_readings_the_fit_is_the_prior() {
        let model = RadioParams::default();
        let mut learner = ChannelLearner::new(&model, &LearningSettings::default());
        learner.refit();
        let e = learner.estimate();
        assert!((e.l0_dbm - model.l0_dbm).abs() < 1e-9);
        assert!(e.wall_loss_db.iter().all(|w| (w - 7.6).abs() < 1e-9));
        assert!(!learner.departs(&model));
    }

    #[test]
    fn censored_readings_pull_a_weak_link_down() {
        // Only links through 3 walls at 30 m, near the floor: dropping the missing
        // packets would fit the strong draws that got through.
        let model = RadioParams::default();
        let truth = per_wall_truth();
        let settings = LearningSettings::default();
        let mut with = ChannelLearner::new(&model, &settings);
        let mut without = ChannelLearner::new(&model, &settings);
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..4_000 {
            let z: f64 = rng.sample(StandardNormal);
            let power = truth.mean_power_dbm(30.0, 3) - truth.fading_std_db() * z;
            let rssi = (power >= settings.sensitivity_dbm).then_some(power);
            with.observe(30.0, 3, rssi);
            if let Some(r) = rssi {
                without.observe(30.0, 3, Some(r));
            }
            with.refit();
        }
        without.refit();
        let want = truth.mean_power_dbm(30.0, 3);
        let mean = |l: &ChannelLearner| RadioModel::new(l.corrected()).mean_power_dbm(30.0, 3);
        assert!(
            (mean(&with) - want).abs() < (mean(&without) - want).abs(),
            "with censoring {} dBm, without {} dBm, truth {want} dBm",
            mean(&with),
            mean(&without)
        );
        assert!((mean(&with) - want).abs() < 1.5);
    }
}
