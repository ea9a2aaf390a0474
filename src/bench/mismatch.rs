//! The model-mismatch sweep (`relaynet mismatch`): how much model error a mission
//! tolerates, and what re-planning and the channel learner buy back.
//!
//! The planner plans with the world's `[radio]` model of eq. (4); the simulated truth
//! departs from it in one documented way at a time ([`departures`]: every wall
//! attenuating, spatially correlated shadowing with correlated fading, a path-loss
//! exponent off by ±0.3), and the team flies each under each [`Strategy`] (open loop,
//! `[sim.replan]`, `[sim.learning]`, both), over seeds. A run *holds* when every waypoint
//! is reached, every node's fraction of samples below `a_i,min` is within `1 − ε` (eq. 9)
//! and no robot collided: `relaynet run`'s exit code 0.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Serialize;

use crate::planner::PlannerSettings;
use crate::sim::{
    self, NullObserver, RunOptions, SimError, SimSettings, TruthChannel, TruthObstacles,
};
use crate::world::World;

use super::BenchError;

/// One way the truth departs from the planner's model.
#[derive(Clone, Debug, PartialEq)]
pub struct Departure {
    /// Its name in tables and plots.
    pub name: &'static str,
    /// The truth channel.
    pub truth: TruthChannel,
}

/// The departures of the sweep, the model itself first.
pub fn departures() -> Vec<Departure> {
    let model = TruthChannel::default();
    vec![
        Departure {
            name: "the model itself",
            truth: model.clone(),
        },
        Departure {
            name: "every wall attenuates",
            truth: TruthChannel {
                obstacle_shadowing: TruthObstacles::PerObstacle,
                ..model.clone()
            },
        },
        Departure {
            name: "σ_S = 8 dB, fading correlation 0.9",
            truth: TruthChannel {
                shadowing_std_db: 8.0,
                fading_correlation: 0.9,
                ..model.clone()
            },
        },
        Departure {
            name: "path-loss exponent +0.3",
            truth: TruthChannel {
                path_loss_exponent_offset: 0.3,
                ..model.clone()
            },
        },
        Departure {
            name: "path-loss exponent −0.3",
            truth: TruthChannel {
                path_loss_exponent_offset: -0.3,
                ..model
            },
        },
    ]
}

/// What the team does about a departure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// Fly the plan.
    OpenLoop,
    /// `[sim.replan] enabled`: re-plan on a measured shortfall.
    Replan,
    /// `[sim.learning] enabled`: learn the channel and re-plan with it.
    Learn,
    /// Both.
    LearnReplan,
}

impl Strategy {
    /// Every strategy, in table order.
    pub const ALL: [Strategy; 4] = [
        Strategy::OpenLoop,
        Strategy::Replan,
        Strategy::Learn,
        Strategy::LearnReplan,
    ];

    /// Its name in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::OpenLoop => "open loop",
            Strategy::Replan => "re-plan",
            Strategy::Learn => "learn",
            Strategy::LearnReplan => "learn + re-plan",
        }
    }

    /// `base` with this strategy's `[sim.replan]` and `[sim.learning]` switches.
    pub fn apply(self, base: &SimSettings, truth: &TruthChannel) -> SimSettings {
        let mut s = base.clone();
        s.truth = truth.clone();
        s.replan.enabled = matches!(self, Strategy::Replan | Strategy::LearnReplan);
        s.learning.enabled = matches!(self, Strategy::Learn | Strategy::LearnReplan);
        s
    }
}

/// One run of the sweep (a row of `runs.csv`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MismatchRun {
    /// The departure's name.
    pub truth: String,
    /// The strategy.
    pub strategy: Strategy,
    /// The run seed.
    pub seed: u64,
    /// Every waypoint reached, every budget held, no collision.
    pub holds: bool,
    /// Waypoints reached, of the mission's.
    pub waypoints_reached: usize,
    /// The mission's waypoints.
    pub waypoints_total: usize,
    /// The worst node's fraction of samples below its a_i,min.
    pub worst_fraction_below: f64,
    /// Re-plans during the flight.
    pub replans: usize,
    /// Learned models taken up.
    pub model_updates: usize,
    /// Planning wall time of the mission, seconds.
    pub planning_time_secs: f64,
}

/// Flies `world` once under `departure` and `strategy` with `seed`.
pub fn run_one(
    world: &World,
    planner: &PlannerSettings,
    sim_base: &SimSettings,
    departure: &Departure,
    strategy: Strategy,
    seed: u64,
    options: &RunOptions,
) -> Result<MismatchRun, SimError> {
    let settings = strategy.apply(sim_base, &departure.truth);
    let r = sim::run_mission(world, planner, &settings, seed, options, &mut NullObserver)?;
    Ok(MismatchRun {
        truth: departure.name.to_owned(),
        strategy,
        seed,
        holds: r.success(),
        waypoints_reached: r.waypoints_reached,
        waypoints_total: r.waypoints_total,
        worst_fraction_below: r.nodes.iter().map(|n| n.fraction_below).fold(0.0, f64::max),
        replans: r.replans,
        model_updates: r.learning.as_ref().map_or(0, |l| l.updates.len()),
        planning_time_secs: r.planning_time_secs,
    })
}

/// The runs of one departure and strategy.
fn of<'a>(runs: &'a [MismatchRun], truth: &str, s: Strategy) -> Vec<&'a MismatchRun> {
    runs.iter()
        .filter(|r| r.truth == truth && r.strategy == s)
        .collect()
}

/// The table: per departure and strategy, runs held of runs, the worst node's % of time
/// below (min–max over the seeds) and the median planning time, as Markdown.
pub fn table(runs: &[MismatchRun]) -> String {
    let mut out = String::from("| truth channel (the planner keeps its model) |");
    for s in Strategy::ALL {
        let _ = write!(out, " {} |", s.name());
    }
    out.push('\n');
    out.push_str(&"|---".repeat(Strategy::ALL.len() + 1));
    out.push_str("|\n");
    for d in departures() {
        if !runs.iter().any(|r| r.truth == d.name) {
            continue;
        }
        let _ = write!(out, "| {} |", d.name);
        for s in Strategy::ALL {
            let rs = of(runs, d.name, s);
            if rs.is_empty() {
                out.push_str(" – |");
                continue;
            }
            let held = rs.iter().filter(|r| r.holds).count();
            let worst = rs.iter().map(|r| r.worst_fraction_below * 100.0);
            let (lo, hi) = worst.fold((f64::INFINITY, 0.0_f64), |(a, b), w| (a.min(w), b.max(w)));
            let mut plan: Vec<f64> = rs.iter().map(|r| r.planning_time_secs).collect();
            plan.sort_by(f64::total_cmp);
            let median = (plan[(plan.len() - 1) / 2] + plan[plan.len() / 2]) / 2.0;
            let _ = write!(
                out,
                " {held}/{}, {lo:.0}–{hi:.0}%, {median:.2} s |",
                rs.len()
            );
        }
        out.push('\n');
    }
    out
}

/// The plot: per departure, the fraction of runs that held under each strategy, one bar
/// per strategy, the departure named above its bars.
pub fn plot(path: &Path, runs: &[MismatchRun]) -> Result<(), BenchError> {
    let ds: Vec<&'static str> = departures()
        .into_iter()
        .map(|d| d.name)
        .filter(|name| runs.iter().any(|r| r.truth == *name))
        .collect();
    super::plot::with_svg_sized(path, (1080, 480), |root| {
        let k = ds.len().max(1) as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Runs with every budget held, by truth channel and strategy",
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..k, 0.0..1.6)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_desc("fraction of runs that held")
            .draw()?;
        let centre = ("sans-serif", 13)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(
            ds.iter()
                .enumerate()
                .map(|(i, d)| Text::new(d.to_string(), (i as f64 + 0.5, 1.07), centre.clone())),
        )?;
        let n = Strategy::ALL.len() as f64;
        let w = 0.8 / n;
        for (j, s) in Strategy::ALL.iter().enumerate() {
            let c = super::plot::PALETTE[j];
            let bars: Vec<(f64, f64)> = ds
                .iter()
                .enumerate()
                .filter_map(|(i, d)| {
                    let rs = of(runs, d, *s);
                    let held = rs.iter().filter(|r| r.holds).count() as f64;
                    (!rs.is_empty())
                        .then(|| (i as f64 + 0.1 + w * j as f64, held / rs.len() as f64))
                })
                .collect();
            chart
                .draw_series(
                    bars.iter()
                        .map(|&(x, h)| Rectangle::new([(x, 0.0), (x + w * 0.9, h)], c.filled())),
                )?
                .label(s.name())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
        Ok(())
    })
}
