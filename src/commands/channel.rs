//! `relaynet channel`: the radio model of a world (eq. 4 and the rate moments), for one
//! link or as a profile against distance.
//!
//! - `relaynet channel WORLD --from X,Y --to X,Y [--json]`: distance, obstacle count,
//!   mean received power and the rate moments `R̄`, `R̃` of that link in the world's map.
//! - `relaynet channel WORLD --profile [--max-distance M] [--step M] [--json]
//!   [--plot FILE.svg]`: `R̄` and its standard deviation `√R̃` against distance, in line of
//!   sight and behind one obstacle, as a table (or JSON) and optionally an SVG plot.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use plotters::prelude::*;
use serde::Serialize;

use relaynet::Point;
use relaynet::radio::{LinkStats, RadioModel, RadioParams};
use relaynet::scenario::Scenario;
use relaynet::world::World;

/// Arguments of `relaynet channel`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["from", "profile"])))]
pub struct Args {
    /// World file: its `[radio]` table and, for a link, its map.
    pub file: PathBuf,
    /// One end of the link, `X,Y` in metres.
    #[arg(long, value_parser = parse_point, requires = "to", allow_hyphen_values = true)]
    pub from: Option<Point>,
    /// The other end of the link, `X,Y` in metres.
    #[arg(long, value_parser = parse_point, requires = "from", allow_hyphen_values = true)]
    pub to: Option<Point>,
    /// Print R̄ and √R̃ against distance, in line of sight and behind one obstacle.
    #[arg(long, conflicts_with_all = ["from", "to"])]
    pub profile: bool,
    /// Largest distance of the profile, metres.
    #[arg(long, default_value_t = 50.0, requires = "profile", allow_negative_numbers = true, value_parser = super::values::positive)]
    pub max_distance: f64,
    /// Distance step of the profile, metres.
    #[arg(long, default_value_t = 1.0, requires = "profile", allow_negative_numbers = true, value_parser = super::values::positive)]
    pub step: f64,
    /// Also plot the profile to this SVG file.
    #[arg(long, requires = "profile")]
    pub plot: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `X,Y` → a point; both finite.
fn parse_point(s: &str) -> Result<Point, String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("expected X,Y, got {s:?}"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{v:?} is not a finite number"))
    };
    Ok(Point::new(parse(x)?, parse(y)?))
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let scenario = Scenario::load(&args.file)?;
    let world = &scenario.world;
    let model = RadioModel::try_new(world.radio.clone())
        .with_context(|| format!("{}", args.file.display()))?;
    match (args.from, args.to) {
        (Some(from), Some(to)) => link(world, &model, from, to, args.json),
        _ => profile(&model, &args),
    }
}

/// One link's prediction, with its ends.
#[derive(Serialize)]
struct LinkReport {
    from: [f64; 2],
    to: [f64; 2],
    #[serde(flatten)]
    stats: LinkStats,
    rate_std: f64,
}

fn link(
    world: &World,
    model: &RadioModel,
    from: Point,
    to: Point,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let bounds = world.map.bounds();
    for (name, p) in [("--from", from), ("--to", to)] {
        let inside = (bounds.min.x..=bounds.max.x).contains(&p.x)
            && (bounds.min.y..=bounds.max.y).contains(&p.y);
        anyhow::ensure!(
            inside,
            "{name} {},{} is outside the map bounds [{}, {}] x [{}, {}]",
            p.x,
            p.y,
            bounds.min.x,
            bounds.max.x,
            bounds.min.y,
            bounds.max.y
        );
    }
    let stats = model.link(&world.map, from, to);
    let report = LinkReport {
        from: [from.x, from.y],
        to: [to.x, to.y],
        stats,
        rate_std: stats.rate_var.sqrt(),
    };
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        outln!("distance_m      {:.3}", stats.distance_m)?;
        outln!("obstacles       {}", stats.obstacles)?;
        outln!("mean_power_dbm  {:.2}", stats.mean_power_dbm)?;
        outln!("rate_mean       {:.6}", stats.rate_mean)?;
        outln!("rate_var        {:.6}", stats.rate_var)?;
        outln!("rate_std        {:.6}", report.rate_std)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// One distance of the profile.
#[derive(Serialize)]
struct ProfileRow {
    distance_m: f64,
    los_mean: f64,
    los_std: f64,
    nlos_mean: f64,
    nlos_std: f64,
}

fn profile(model: &RadioModel, args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.max_distance.is_finite() && args.max_distance > 0.0,
        "--max-distance must be a positive number, got {}",
        args.max_distance
    );
    anyhow::ensure!(
        args.step.is_finite() && args.step > 0.0 && args.max_distance / args.step <= 1e6,
        "--step must be positive and at most a million steps, got {}",
        args.step
    );
    let steps = (args.max_distance / args.step).round().max(1.0) as usize;
    let rows: Vec<ProfileRow> = (1..=steps)
        .map(|k| {
            let d = (k as f64 * args.step).min(args.max_distance);
            let los = model.link_stats(d, 0);
            let nlos = model.link_stats(d, 1);
            ProfileRow {
                distance_m: d,
                los_mean: los.rate_mean,
                los_std: los.rate_var.sqrt(),
                nlos_mean: nlos.rate_mean,
                nlos_std: nlos.rate_var.sqrt(),
            }
        })
        .collect();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        outln!("# {}", describe(model.params()))?;
        outln!(
            "{:>10} {:>10} {:>10} {:>10} {:>10}",
            "distance_m",
            "los_mean",
            "los_std",
            "nlos_mean",
            "nlos_std"
        )?;
        for r in &rows {
            outln!(
                "{:>10.2} {:>10.6} {:>10.6} {:>10.6} {:>10.6}",
                r.distance_m,
                r.los_mean,
                r.los_std,
                r.nlos_mean,
                r.nlos_std
            )?;
        }
    }
    if let Some(path) = &args.plot {
        plot(path, model.params(), &rows)
            .map_err(|e| anyhow::anyhow!("writing the plot {}: {e}", path.display()))?;
        if !args.json {
            outln!("# plot written to {}", path.display())?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn describe(p: &RadioParams) -> String {
    format!(
        "L0 = {} dBm, n = {}, W = {} dB ({:?}), σ_F² = {} dB², N0 = {} dBm, rate map {:?}",
        p.l0_dbm,
        p.path_loss_exponent,
        p.nlos_db,
        p.shadowing,
        p.fading_var_db2,
        p.noise_dbm,
        p.rate_map()
    )
}

/// Picks (R̄, √R̃) of one curve from a profile row.
type MomentsOf = fn(&ProfileRow) -> (f64, f64);

/// R̄ with a ±√R̃ band against distance, line of sight and not.
fn plot(
    path: &std::path::Path,
    params: &RadioParams,
    rows: &[ProfileRow],
) -> Result<(), Box<dyn std::error::Error>> {
    let max_d = rows.last().map_or(1.0, |r| r.distance_m);
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Rate against distance (L0 = {} dBm, n = {}, W = {} dB, σ_F² = {} dB²)",
                params.l0_dbm, params.path_loss_exponent, params.nlos_db, params.fading_var_db2
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..max_d, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("distance (m)")
        .y_desc("rate R (normalised)")
        .draw()?;
    let series: [(&str, RGBColor, MomentsOf); 2] = [
        ("line of sight", BLUE, |r| (r.los_mean, r.los_std)),
        ("one obstacle", RED, |r| (r.nlos_mean, r.nlos_std)),
    ];
    for (label, color, pick) in series {
        let mean = rows.iter().map(|r| (r.distance_m, pick(r).0));
        chart
            .draw_series(LineSeries::new(mean, color.stroke_width(2)))?
            .label(format!("{label}: R̄"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        for sign in [-1.0, 1.0] {
            let band = rows.iter().map(move |r| {
                let (m, s) = pick(r);
                (r.distance_m, (m + sign * s).clamp(0.0, 1.0))
            });
            let series = chart.draw_series(LineSeries::new(band, color.mix(0.45)))?;
            if sign > 0.0 {
                series
                    .label(format!("{label}: R̄ ± √R̃"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.mix(0.45))
                    });
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_point_accepts_pairs_and_rejects_junk() {
        assert_eq!(parse_point("1.5,-2").unwrap(), Point::new(1.5, -2.0));
        assert_eq!(parse_point(" 3 , 4 ").unwrap(), Point::new(3.0, 4.0));
        assert!(parse_point("1.5").is_err());
        assert!(parse_point("a,2").is_err());
        assert!(parse_point("nan,2").is_err());
    }

    #[test]
    fn profile_writes_a_plot() {
        let dir = tempfile::tempdir().unwrap();
        let svg = dir.path().join("profile.svg");
        let args = Args {
            file: PathBuf::new(),
            from: None,
            to: None,
            profile: true,
            max_distance: 30.0,
            step: 0.5,
            plot: Some(svg.clone()),
            json: true,
        };
        let model = RadioModel::new(RadioParams::default());
        profile(&model, &args).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("polyline"));
    }
}
