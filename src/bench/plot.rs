//! SVG plots of a sweep (plotters' SVG backend): Fig. 5b (mean planning time against
//! a_min, one line per N), Fig. 5c (spread over trials for one a_min, box plots per N),
//! a heat map of the solved fraction over N × a_min, and the ablation comparison.
//!
//! Figs. 5b, 5c and the heat map are drawn for each whole-planner variant of the sweep
//! (`default`, or each preset of `--variants`; [`super::Variant::is_whole_planner`]), each
//! in files of its own ([`super::OutputPaths::plots_of`]); the ablation plot compares
//! all variants side by side. Times are over solved trials, as in [`super::CellSummary`].

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::ranged1d::SegmentValue;
use plotters::data::Quartiles;
use plotters::prelude::*;

use super::rows::Row;
use super::summary::{CellSummary, VariantSummary, variant_rank};
use super::{BenchError, OutputPaths, rate_key};

/// A colour-blind-safe qualitative palette (Tableau 10).
pub(super) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

const SIZE: (u32, u32) = (720, 480);

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn plot_err(path: &Path) -> impl Fn(String) -> BenchError + '_ {
    move |problem| BenchError::Plot {
        path: path.to_path_buf(),
        problem,
    }
}

/// Runs `draw` on a fresh SVG canvas at `path` and writes it.
fn with_svg(
    path: &Path,
    draw: impl FnOnce(&Area<'_>) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), BenchError> {
    with_svg_sized(path, SIZE, draw)
}

/// [`with_svg`] with a canvas of `size` pixels.
pub(super) fn with_svg_sized(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), BenchError> {
    let err = plot_err(path);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        draw(&root).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    super::rows::write_atomic(path, svg.as_bytes())
}

fn no_data(root: &Area<'_>, title: &str, why: &str) -> Result<(), Box<dyn std::error::Error>> {
    root.draw(&Text::new(title.to_owned(), (40, 30), ("sans-serif", 22)))?;
    root.draw(&Text::new(why.to_owned(), (40, 80), ("sans-serif", 16)))?;
    Ok(())
}

/// The title `base`, naming the variant unless it is `default`.
fn titled(base: &str, variant: &str) -> String {
    if variant == "default" {
        base.to_owned()
    } else {
        format!("{base}, {variant}")
    }
}

/// Fig. 5b: mean planning time of solved trials against a_min, one line per N (variant
/// `variant`). The time axis is logarithmic when the means span more than a decade.
pub fn plot_mean_time(path: &Path, cells: &[CellSummary], variant: &str) -> Result<(), BenchError> {
    let cells: Vec<&CellSummary> = cells.iter().filter(|c| c.variant == variant).collect();
    let points: Vec<(usize, f64, f64)> = cells
        .iter()
        .filter_map(|c| c.time.map(|t| (c.n_robots, c.a_min, t.mean.max(1e-6))))
        .collect();
    let title = titled("Mean planning time (Fig. 5b)", variant);
    let title = title.as_str();
    with_svg(path, |root| {
        if points.is_empty() {
            return no_data(root, title, "no solved trial");
        }
        let (xmin, xmax) = minmax(cells.iter().map(|c| c.a_min));
        let (ymin, ymax) = minmax(points.iter().map(|p| p.2));
        let pad = ((xmax - xmin) * 0.05).max(0.02);
        let x = (xmin - pad)..(xmax + pad);
        let mut ns: Vec<usize> = points.iter().map(|p| p.0).collect();
        ns.dedup();
        let mut b = ChartBuilder::on(root);
        b.caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60);
        let series = |n: usize| {
            let mut v: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.0 == n)
                .map(|p| (p.1, p.2))
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        };
        if ymax / ymin > 10.0 {
            let mut chart = b.build_cartesian_2d(x, ((ymin / 1.5)..(ymax * 1.5)).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("a_min (leader rate)")
                .y_desc("planning time, s (log)")
                .y_label_formatter(&|v| secs_label(*v))
                .draw()?;
            for (k, &n) in ns.iter().enumerate() {
                let c = PALETTE[k % PALETTE.len()];
                let s = series(n);
                chart
                    .draw_series(LineSeries::new(s.clone(), c.stroke_width(2)))?
                    .label(format!("N = {n}"))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart.draw_series(s.into_iter().map(|p| Circle::new(p, 4, c.filled())))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        } else {
            let mut chart = b.build_cartesian_2d(x, 0.0..(ymax * 1.15))?;
            chart
                .configure_mesh()
                .x_desc("a_min (leader rate)")
                .y_desc("planning time, s")
                .y_label_formatter(&|v| secs_label(*v))
                .draw()?;
            for (k, &n) in ns.iter().enumerate() {
                let c = PALETTE[k % PALETTE.len()];
                let s = series(n);
                chart
                    .draw_series(LineSeries::new(s.clone(), c.stroke_width(2)))?
                    .label(format!("N = {n}"))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart.draw_series(s.into_iter().map(|p| Circle::new(p, 4, c.filled())))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        Ok(())
    })
}

/// Short axis labels for seconds spanning many decades.
fn secs_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-2..1e4).contains(&a) {
        format!("{v:.0e}")
    } else if a < 1.0 {
        format!("{v:.2}")
    } else if a < 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.0}")
    }
}

fn minmax(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    })
}

/// Fig. 5c: box plots (quartiles; whiskers at the extremes within 1.5 IQR) of the
/// solved trials' planning times per N at `a_min = rate` (variant `variant`), each trial
/// drawn as a dot. The time axis is logarithmic when the times span more than 30×.
pub fn plot_spread(path: &Path, rows: &[Row], rate: f64, variant: &str) -> Result<(), BenchError> {
    let title = format!("Planning time over trials, a_min = {rate} (Fig. 5c)");
    let times = |r: &Row| {
        if r.solved {
            vec![r.planning_time_secs]
        } else {
            Vec::new()
        }
    };
    let axis = "time of solved trials, s";
    plot_spread_of(path, rows, rate, variant, &title, axis, times)
}

/// Box plots as [`plot_spread`]'s of the planning time of every solved subtask per N at
/// `a_min = rate`, the failed trials' solved subtasks included: how planning a subtask
/// scales with the team.
pub fn plot_subtask_spread(
    path: &Path,
    rows: &[Row],
    rate: f64,
    variant: &str,
) -> Result<(), BenchError> {
    let title = format!("Planning time per solved subtask, a_min = {rate}");
    let times = |r: &Row| r.subtask_secs[..r.subtasks_solved.min(r.subtask_secs.len())].to_vec();
    let axis = "time of solved subtasks, s";
    plot_spread_of(path, rows, rate, variant, &title, axis, times)
}

fn plot_spread_of(
    path: &Path,
    rows: &[Row],
    rate: f64,
    variant: &str,
    title: &str,
    axis: &str,
    times: impl Fn(&Row) -> Vec<f64>,
) -> Result<(), BenchError> {
    let rows: Vec<&Row> = rows
        .iter()
        .filter(|r| r.variant == variant && rate_key(r.a_min) == rate_key(rate))
        .collect();
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n_robots).collect();
    ns.sort_unstable();
    ns.dedup();
    let title = titled(title, variant);
    let groups: Vec<(i32, Vec<f64>)> = ns
        .iter()
        .map(|&n| {
            let t = rows
                .iter()
                .filter(|r| r.n_robots == n)
                .flat_map(|r| times(r))
                .map(|t| t.max(1e-6))
                .collect();
            (n as i32, t)
        })
        .collect();
    let (ymin, ymax) = minmax(groups.iter().flat_map(|g| g.1.iter().copied()));
    with_svg(path, |root| {
        if !ymax.is_finite() {
            return no_data(root, &title, &format!("nothing solved at a_min = {rate}"));
        }
        let (n0, n1) = (ns[0] as i32, ns[ns.len() - 1] as i32);
        let mut b = ChartBuilder::on(root);
        b.caption(&title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60);
        let x = (n0..n1).into_segmented();
        if ymax / ymin > 30.0 {
            let y = ((ymin / 1.5) as f32..(ymax * 1.5) as f32).log_scale();
            let mut chart = b.build_cartesian_2d(x, y)?;
            mesh_and_boxes(&mut chart, &groups, &format!("{axis} (log)"))?;
        } else {
            let mut chart = b.build_cartesian_2d(x, 0f32..(ymax * 1.1) as f32)?;
            mesh_and_boxes(&mut chart, &groups, axis)?;
        }
        Ok(())
    })
}

type SpreadChart<'a, 'b, Y> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<
        plotters::coord::ranged1d::SegmentedCoord<plotters::coord::types::RangedCoordi32>,
        Y,
    >,
>;

fn mesh_and_boxes<Y>(
    chart: &mut SpreadChart<'_, '_, Y>,
    groups: &[(i32, Vec<f64>)],
    y_desc: &str,
) -> Result<(), Box<dyn std::error::Error>>
where
    Y: Ranged<ValueType = f32> + plotters::coord::ranged1d::ValueFormatter<f32>,
{
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("team size N")
        .y_desc(y_desc)
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(n) | SegmentValue::Exact(n) => n.to_string(),
            SegmentValue::Last => String::new(),
        })
        .y_label_formatter(&|v| secs_label(f64::from(*v)))
        .draw()?;
    for (k, (n, t)) in groups.iter().enumerate() {
        if t.is_empty() {
            continue;
        }
        let c = PALETTE[k % PALETTE.len()];
        let q = Quartiles::new(t);
        chart.draw_series(std::iter::once(
            Boxplot::new_vertical(SegmentValue::CenterOf(*n), &q)
                .width(30)
                .whisker_width(0.5)
                .style(c.stroke_width(2)),
        ))?;
        chart.draw_series(t.iter().map(|&y| {
            Circle::new(
                (SegmentValue::CenterOf(*n), y as f32),
                3,
                c.mix(0.6).filled(),
            )
        }))?;
    }
    Ok(())
}

/// Heat map of the solved fraction over N × a_min (variant `variant`), each cell
/// labelled `solved/trials`.
pub fn plot_solved_heatmap(
    path: &Path,
    cells: &[CellSummary],
    variant: &str,
) -> Result<(), BenchError> {
    let cells: Vec<&CellSummary> = cells.iter().filter(|c| c.variant == variant).collect();
    let mut rates: Vec<i64> = cells.iter().map(|c| rate_key(c.a_min)).collect();
    rates.sort_unstable();
    rates.dedup();
    let mut ns: Vec<usize> = cells.iter().map(|c| c.n_robots).collect();
    ns.sort_unstable();
    ns.dedup();
    let title = titled("Solved fraction over N and a_min", variant);
    let title = title.as_str();
    with_svg(path, |root| {
        if cells.is_empty() {
            return no_data(root, title, "no trial");
        }
        let (n0, n1) = (ns[0] as i32, ns[ns.len() - 1] as i32);
        let k = rates.len() as i32;
        let rate_label = |i: i32| {
            rates
                .get(i as usize)
                .map(|r| format!("{}", *r as f64 / 1e6))
                .unwrap_or_default()
        };
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((0..k - 1).into_segmented(), (n0..n1).into_segmented())?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("a_min (leader rate)")
            .y_desc("team size N")
            .x_labels(rates.len())
            .y_labels(ns.len())
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => rate_label(*i),
                _ => String::new(),
            })
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(n) => n.to_string(),
                _ => String::new(),
            })
            .draw()?;
        for c in &cells {
            let Some(i) = rates.iter().position(|&r| r == rate_key(c.a_min)) else {
                continue;
            };
            let (i, n) = (i as i32, c.n_robots as i32);
            let f = c.solved_fraction();
            // Red (none solved) through yellow to green (all solved).
            let color = HSLColor(f * 120.0 / 360.0, 0.65, 0.55);
            chart.draw_series(std::iter::once(Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(n)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(n + 1)),
                ],
                color.filled(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{}/{}", c.solved, c.trials),
                (SegmentValue::CenterOf(i), SegmentValue::CenterOf(n)),
                ("sans-serif", 16).into_font().color(&BLACK).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                ),
            )))?;
        }
        Ok(())
    })
}

/// The ablation plot: per variant, the median planning time of its solved trials (bars)
/// with the solved fraction printed above each bar.
pub fn plot_ablation(path: &Path, variants: &[VariantSummary]) -> Result<(), BenchError> {
    let mut vs: Vec<&VariantSummary> = variants.iter().collect();
    vs.sort_by_key(|v| variant_rank(&v.variant));
    let title = "Variants: median planning time of solved trials";
    let ymax = vs
        .iter()
        .filter_map(|v| v.time.map(|t| t.median))
        .fold(0.0, f64::max);
    with_svg_sized(path, (960, 480), |root| {
        if vs.is_empty() || ymax <= 0.0 {
            return no_data(root, title, "no solved trial");
        }
        let k = vs.len() as i32;
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((0..k - 1).into_segmented(), 0.0..ymax * 1.25)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(vs.len())
            .x_label_style(("sans-serif", 12))
            .y_desc("median planning time, s")
            .y_label_formatter(&|v| secs_label(*v))
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => vs
                    .get(*i as usize)
                    .map(|v| v.variant.clone())
                    .unwrap_or_default(),
                _ => String::new(),
            })
            .draw()?;
        for (i, v) in vs.iter().enumerate() {
            let i = i as i32;
            let c = PALETTE[i as usize % PALETTE.len()];
            let m = v.time.map(|t| t.median).unwrap_or(0.0);
            let mut bar = Rectangle::new(
                [
                    (SegmentValue::Exact(i), 0.0),
                    (SegmentValue::Exact(i + 1), m),
                ],
                c.filled(),
            );
            bar.set_margin(0, 0, 12, 12);
            chart.draw_series(std::iter::once(bar))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{}/{} solved", v.solved, v.trials),
                (SegmentValue::CenterOf(i), m + ymax * 0.08),
                ("sans-serif", 14).into_font().color(&BLACK).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                ),
            )))?;
        }
        Ok(())
    })
}

/// Writes every plot of a sweep next to its CSV: Figs. 5b and 5c and the solved heat map
/// of each whole-planner variant, and (when there are several variants) the ablation
/// plot. `spread_rate` picks Fig. 5c's a_min; `None` takes the largest a_min with a
/// solved trial of the variant.
pub fn plot_all(
    paths: &OutputPaths,
    rows: &[Row],
    cells: &[CellSummary],
    variants: &[VariantSummary],
    spread_rate: Option<f64>,
) -> Result<Vec<std::path::PathBuf>, BenchError> {
    let mut whole: Vec<&str> = variants
        .iter()
        .map(|v| v.variant.as_str())
        .filter(|v| super::Variant::is_whole_planner(v))
        .collect();
    if whole.is_empty() {
        whole.push("default");
    }
    let mut written = Vec::new();
    for variant in whole {
        let out = paths.plots_of(variant);
        plot_mean_time(&out.fig5b, cells, variant)?;
        let rate = spread_rate
            .or_else(|| {
                cells
                    .iter()
                    .filter(|c| c.variant == variant && c.solved > 0)
                    .map(|c| c.a_min)
                    .max_by(f64::total_cmp)
            })
            .unwrap_or(0.0);
        plot_spread(&out.fig5c, rows, rate, variant)?;
        plot_subtask_spread(&out.subtasks, rows, rate, variant)?;
        plot_solved_heatmap(&out.solved, cells, variant)?;
        written.extend([out.fig5b, out.fig5c, out.subtasks, out.solved]);
    }
    if variants.len() > 1 {
        plot_ablation(&paths.ablation, variants)?;
        written.push(paths.ablation.clone());
    }
    Ok(written)
}
