//! The channel in the loop: the truth channel that draws `R̂_ij(t)`, eq. (1) on the
//! measured rates, and the planner's prediction `ā_i(t)`, `ã_i(t)` at the same
//! configuration.
//!
//! The truth received power of the link `{i, j}` at a sample is
//!
//! ```text
//! P̂_ij = L0 − 10 n log10(d_ij) − W_truth(i, j) − S_ij − F_ij
//! ```
//!
//! with `W_truth` the obstacle shadowing of [`TruthObstacles`], `S_ij` the optional
//! Gudmundson term and `F_ij` the fading (AR(1) across samples when
//! `fading_correlation > 0`), one draw per unordered pair; `R̂_ij = R̂_ji =
//! rate_of_power(P̂_ij)`. With the defaults (`S = 0`, independent `F ~ N(0, σ_F²)`,
//! the planner's `W`) this is exactly the model the planner predicts with.
//!
//! The channel is reciprocal, so a pair's two directions carry one rate: the prediction's
//! ã_i is exact in the reciprocal form of eq. (1)'s variance
//! ([`Variance::Reciprocal`](crate::routing::Variance)); the independent form (the
//! paper's) overstates it where α routes both ways over a pair. The prediction uses the
//! form of the planner's routing settings.

use nalgebra::DMatrix;
use rand::RngExt;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;

use crate::Point;
use crate::radio::{RadioModel, ShadowingModel};
use crate::routing::{Variance, end_to_end_moments, node_rate};
use crate::world::World;

use super::{TruthChannel, TruthObstacles};

pub(crate) struct Channel {
    /// The planner's model: predictions.
    model: RadioModel,
    /// The planner's form of ã_i: predictions.
    variance: Variance,
    /// The truth's mean power when its obstacle shadowing differs from the model's.
    truth: Option<RadioModel>,
    settings: TruthChannel,
    sigma_f_db: f64,
    rng: StdRng,
    /// Per unordered pair (i < j, row-major upper triangle): fading state, dB.
    fading_db: Vec<f64>,
    /// Per unordered pair: extra shadowing state, dB.
    shadow_db: Vec<f64>,
    /// Node positions at the previous sample (for the shadowing decorrelation).
    last_nodes: Vec<Point>,
    /// Whether the states above hold a previous sample.
    primed: bool,
    // Workspaces, reused every sample.
    pub nodes: Vec<Point>,
    pub rbar: DMatrix<f64>,
    pub rvar: DMatrix<f64>,
    pub rhat: DMatrix<f64>,
    pub abar: Vec<f64>,
    pub avar: Vec<f64>,
    pub a_hat: Vec<f64>,
    /// Per unordered pair (the order of `fading_db`): the truth received power of the
    /// sample, dBm, the link's length, m, and the obstacles it crosses.
    pub links: Vec<LinkReading>,
    /// Per unordered pair: the truth's mean received power at the pair's positions, dBm.
    mean_dbm: Vec<f64>,
    /// Per node: whether it moved since the last sample (all, before the first).
    moved: Vec<bool>,
}

/// One link at one sample, as the truth channel drew it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LinkReading {
    pub power_dbm: f64,
    pub distance_m: f64,
    pub obstacles: u32,
}

impl Channel {
    /// `model` is the planner's radio model (normally `RadioModel::new(world.radio)`) and
    /// `variance` its form of ã_i.
    pub fn new(
        world: &World,
        truth: &TruthChannel,
        model: RadioModel,
        variance: Variance,
        rng: StdRng,
    ) -> Self {
        let n = world.n_robots() + 1;
        let settings = truth.clone();
        // The truth's mean power; the rate map is always the model's (a custom map cannot
        // be rebuilt from parameters, and mean power does not depend on it).
        let mut params = model.params().clone();
        params.shadowing = match settings.obstacle_shadowing {
            TruthObstacles::Planner => params.shadowing,
            TruthObstacles::PerObstacle => ShadowingModel::PerObstacle,
            TruthObstacles::Binary => ShadowingModel::Binary,
        };
        params.path_loss_exponent =
            (params.path_loss_exponent + settings.path_loss_exponent_offset).max(0.0);
        let truth = (params != *model.params()).then(|| RadioModel::new(params));
        let pairs = n * (n - 1) / 2;
        Self {
            sigma_f_db: model.params().fading_var_db2.max(0.0).sqrt(),
            model,
            variance,
            truth,
            settings,
            rng,
            fading_db: vec![0.0; pairs],
            shadow_db: vec![0.0; pairs],
            last_nodes: vec![Point::origin(); n],
            primed: false,
            nodes: vec![Point::origin(); n],
            rbar: DMatrix::zeros(n, n),
            rvar: DMatrix::zeros(n, n),
            rhat: DMatrix::zeros(n, n),
            abar: vec![0.0; n],
            avar: vec![0.0; n],
            a_hat: vec![0.0; n],
            links: vec![LinkReading::default(); pairs],
            mean_dbm: vec![0.0; pairs],
            moved: Vec::with_capacity(n),
        }
    }

    /// One sample at base + `robots` under `alpha`: fills every workspace. A node whose
    /// `radio_off` entry is set delivers nothing on any link.
    pub fn sample(
        &mut self,
        world: &World,
        robots: &[Point],
        alpha: &DMatrix<f64>,
        radio_off: &[bool],
    ) {
        self.nodes[0] = world.team.base;
        self.nodes[1..].copy_from_slice(robots);
        let map = &world.map;
        let n = self.nodes.len();
        // Each pair's line of sight, the largest part of a sample's cost, is queried once
        // for the prediction and the truth, and not at all while both its nodes stand (a
        // held configuration, a stopped robot): such a pair keeps its length, obstacle
        // count, predicted moments and truth mean power.
        self.moved.clear();
        let (nodes, last) = (&self.nodes, &self.last_nodes);
        let primed = self.primed;
        self.moved
            .extend((0..n).map(|i| !primed || nodes[i] != last[i]));

        let rho_f = self.settings.fading_correlation;
        let keep_f = (1.0 - rho_f * rho_f).sqrt();
        let sigma_s = self.settings.shadowing_std_db;
        let d_c = self.settings.shadowing_decorrelation_m;
        let mut k = 0;
        for i in 0..n {
            self.rhat[(i, i)] = 0.0;
            self.rbar[(i, i)] = 0.0;
            self.rvar[(i, i)] = 0.0;
            for j in i + 1..n {
                let (a, b) = (self.nodes[i], self.nodes[j]);
                if self.moved[i] || self.moved[j] {
                    let obstacles = map.obstacles_between(a, b);
                    // Prediction: the planner's pipeline.
                    let (m, v) = self.model.moments_d2((b - a).norm_squared(), obstacles);
                    self.rbar[(i, j)] = m;
                    self.rbar[(j, i)] = m;
                    self.rvar[(i, j)] = v;
                    self.rvar[(j, i)] = v;
                    let d = (a - b).norm();
                    self.links[k].distance_m = d;
                    self.links[k].obstacles = obstacles;
                    self.mean_dbm[k] = self
                        .truth
                        .as_ref()
                        .unwrap_or(&self.model)
                        .mean_power_dbm(d, obstacles);
                }
                // Truth.
                let z: f64 = self.rng.sample(StandardNormal);
                let f = if self.primed {
                    rho_f * self.fading_db[k] + keep_f * self.sigma_f_db * z
                } else {
                    self.sigma_f_db * z
                };
                self.fading_db[k] = f;
                let s = if sigma_s > 0.0 {
                    let z: f64 = self.rng.sample(StandardNormal);
                    let s = if self.primed {
                        let moved = (self.nodes[i] - self.last_nodes[i]).norm()
                            + (self.nodes[j] - self.last_nodes[j]).norm();
                        let rho = (-moved / d_c).exp();
                        rho * self.shadow_db[k] + (1.0 - rho * rho).sqrt() * sigma_s * z
                    } else {
                        sigma_s * z
                    };
                    self.shadow_db[k] = s;
                    s
                } else {
                    0.0
                };
                let dead = radio_off.get(i).copied().unwrap_or(false)
                    || radio_off.get(j).copied().unwrap_or(false);
                let power_dbm = if dead {
                    f64::NEG_INFINITY
                } else {
                    self.mean_dbm[k] - s - f
                };
                self.links[k].power_dbm = power_dbm;
                let rate = if dead {
                    0.0
                } else {
                    self.model.rate_of_power(power_dbm)
                };
                self.rhat[(i, j)] = rate;
                self.rhat[(j, i)] = rate;
                k += 1;
            }
        }
        end_to_end_moments(
            alpha,
            &self.rbar,
            &self.rvar,
            self.variance,
            &mut self.abar,
            &mut self.avar,
        );
        self.last_nodes.copy_from_slice(&self.nodes);
        self.primed = true;

        // Eq. (1) on the measured rates; node 0 (the sink) is 0 by convention.
        self.a_hat[0] = 0.0;
        for i in 1..n {
            self.a_hat[i] = node_rate(alpha, &self.rhat, i);
        }
    }
}
