//! `relaynet check WORLD`: validate a world file and print what it holds.
//!
//! The summary lists the map, team, requirements, mission and radio, then every
//! `[radio]`, `[planner]` and `[sim]` setting (with `[sim.truth]` and `[sim.replan]`)
//! that differs from its default. `--json` prints the whole validated world instead.
//!
//! It also checks what validation alone does not: that the leader's disk can get from
//! its start to every waypoint, and that the planner's goal prediction (Alg. 3), which
//! lays a path from the base to each waypoint, finds one. A waypoint that fails is a
//! warning (exit 0); with `--strict` it is an error (exit 2).
//!
//! For each waypoint it then gives the margin a_Δ of eq. (5) with the whole team laid
//! along the route from the base, relays at its corners or at equal links and the leader
//! at the goal (the chain configuration the planner's chain sampler aims for,
//! [`Planner::chain_route_choices`], the best of its routes): a_Δ ≥ 0 shows the goal
//! feasible for this team and by how much; a negative margin says that this chain falls
//! short, not that every configuration does.

use std::fmt::Write as _;
use std::process::ExitCode;

use serde_json::{Value, json};

use relaynet::Point;
use relaynet::planner::{Planner, PlannerSettings};
use relaynet::radio::RadioParams;
use relaynet::scenario::Scenario;
use relaynet::sim::SimSettings;
use relaynet::world::OccupancyGrid;

/// Arguments of `relaynet check`.
#[derive(clap::Args)]
pub struct Args {
    /// World file (TOML).
    pub file: std::path::PathBuf,
    /// Print the whole validated world as JSON (every setting, defaults included) instead
    /// of the summary.
    #[arg(long)]
    pub json: bool,
    /// Make an unreachable waypoint an error (exit 2) instead of a warning.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub team: super::TeamArgs,
}

/// Runs the command: exit 0 with a summary (warnings on standard error), or the error
/// (exit 2 through main).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut scenario = Scenario::load(&args.file)?;
    args.team.apply(&mut scenario, &args.file)?;
    let mut planner = Planner::try_new(&scenario.world, &scenario.planner)?;
    let problems = reach_problems(&scenario, &mut planner);
    let margins = chain_margins(&scenario, &mut planner);
    if args.json {
        let mut w = world_json(&scenario, &problems);
        w["chain_a_delta"] = json!(margins);
        outln!("{}", serde_json::to_string_pretty(&w)?)?;
    } else {
        out!("{}", summary(&scenario))?;
        match problems.len() {
            0 => outln!(
                "reach     every waypoint: the leader's disk from its start, the planner's path from the base"
            )?,
            n => outln!("reach     {n} problem(s), below")?,
        }
        out!("{}", margin_lines(&scenario, &margins))?;
    }
    let file = args.file.display();
    for p in &problems {
        if args.strict {
            errln!("error: {file}: {p}");
        } else {
            errln!("warning: {file}: {p}");
        }
    }
    if args.strict && !problems.is_empty() {
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

/// Cells of the search grid within which a point snaps to a free cell (the grid is
/// conservative near walls), as the planner's own paths do.
const SNAP_CELLS: usize = 2;

/// Why waypoints cannot be reached: by the leader's disk from its start (a flood fill
/// over the map inflated by the radius), or by the path the planner's goal prediction
/// lays from the base ([`Planner::shortest_path`]). One sentence per problem.
pub fn reach_problems(s: &Scenario, planner: &mut Planner<'_>) -> Vec<String> {
    let w = &s.world;
    let radius = w.team.radius_m;
    let grid = w.map.rasterize(s.planner.grid_resolution_m, radius);
    let leader_start = w.team.robots[w.team.leader - 1];
    let reached = snap(&grid, leader_start).map(|cell| flood(&grid, cell));
    let mut problems = Vec::new();
    let mut from_base = 0;
    for (k, &wp) in w.mission.waypoints.iter().enumerate() {
        let at = format!("waypoint {} at {}", k + 1, pt(wp));
        let leader_ok = match (&reached, snap(&grid, wp)) {
            (Some(mask), Some((c, r))) => mask[r * grid.width + c],
            _ => false,
        };
        if !leader_ok {
            problems.push(format!(
                "{at}: the leader's disk (radius {radius} m) has no obstacle-free path to it from its start {}",
                pt(leader_start)
            ));
        }
        if planner.shortest_path(w.team.base, wp).is_some() {
            from_base += 1;
        } else {
            problems.push(format!(
                "{at}: no obstacle-free path from the base {} to it, which the planner's goal prediction (Alg. 3) needs, so `run` would stop there",
                pt(w.team.base)
            ));
        }
    }
    if from_base == 0 && !w.mission.waypoints.is_empty() {
        problems.push(format!(
            "the base {} sees no free space that leads to a waypoint: it is walled off, or inside an obstacle",
            pt(w.team.base)
        ));
    }
    problems
}

/// Per waypoint, eq. (5)'s a_Δ with the team laid along the best of the chain's routes
/// from the base (see the module doc); `None` where no route reaches it.
pub fn chain_margins(s: &Scenario, planner: &mut Planner<'_>) -> Vec<Option<f64>> {
    s.world
        .mission
        .waypoints
        .iter()
        .map(|&wp| {
            planner
                .chain_route_choices(wp)
                .iter()
                .map(|c| c.a_delta)
                .filter(|a| a.is_finite())
                .max_by(f64::total_cmp)
        })
        .collect()
}

/// The `chain` lines of the summary: one per waypoint, with its margin.
fn margin_lines(s: &Scenario, margins: &[Option<f64>]) -> String {
    let n = s.world.n_robots();
    let mut out = format!(
        "chain     a_Δ of eq. (5) with the {n} robots along the route from the base (≥ 0: feasible)\n"
    );
    for (k, (wp, m)) in s.world.mission.waypoints.iter().zip(margins).enumerate() {
        let verdict = match m {
            Some(a) if *a >= 0.0 => format!("{a:+.3}"),
            Some(a) => format!("{a:+.3} (this chain falls short)"),
            None => "no route from the base".into(),
        };
        let _ = writeln!(out, "          {} at {}: {verdict}", k + 1, pt(*wp));
    }
    out
}

/// The free cell of `grid` nearest to `p`, within [`SNAP_CELLS`].
fn snap(grid: &OccupancyGrid, p: Point) -> Option<(usize, usize)> {
    let res = grid.resolution_m;
    let c = ((p.x - grid.origin.x) / res).floor();
    let r = ((p.y - grid.origin.y) / res).floor();
    let clamp = |v: f64, n: usize| v.clamp(0.0, n.saturating_sub(1) as f64) as usize;
    let (c, r) = (clamp(c, grid.width), clamp(r, grid.height));
    let s = SNAP_CELLS;
    let mut best: Option<((usize, usize), usize)> = None;
    for rr in r.saturating_sub(s)..=(r + s).min(grid.height.saturating_sub(1)) {
        for cc in c.saturating_sub(s)..=(c + s).min(grid.width.saturating_sub(1)) {
            if grid.occupied[rr * grid.width + cc] {
                continue;
            }
            let d = cc.abs_diff(c).pow(2) + rr.abs_diff(r).pow(2);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some(((cc, rr), d));
            }
        }
    }
    best.map(|(cell, _)| cell)
}

/// The free cells reachable from `start` through shared edges (motions between the
/// centres of edge neighbours are free for the disk; see `Map::rasterize`).
fn flood(grid: &OccupancyGrid, start: (usize, usize)) -> Vec<bool> {
    let (w, h) = (grid.width, grid.height);
    let mut seen = vec![false; w * h];
    let mut stack = vec![start];
    seen[start.1 * w + start.0] = true;
    while let Some((c, r)) = stack.pop() {
        let neighbours = [
            (c.wrapping_sub(1), r),
            (c + 1, r),
            (c, r.wrapping_sub(1)),
            (c, r + 1),
        ];
        for (nc, nr) in neighbours {
            if nc < w && nr < h && !seen[nr * w + nc] && !grid.occupied[nr * w + nc] {
                seen[nr * w + nc] = true;
                stack.push((nc, nr));
            }
        }
    }
    seen
}

/// The settings of `value` that differ from `default`, as `key = value (default d)`
/// lines, keys dotted below `prefix` (`planner.sampler`, `sim.truth.shadowing_std_db`).
fn differences(prefix: &str, value: &Value, default: &Value, out: &mut Vec<String>) {
    match (value, default) {
        (Value::Object(v), Value::Object(d)) => {
            for (key, val) in v {
                let path = format!("{prefix}.{key}");
                differences(&path, val, d.get(key).unwrap_or(&Value::Null), out);
            }
        }
        _ if value != default => out.push(format!("{prefix} = {value} (default {default})")),
        _ => {}
    }
}

/// Every `[radio]`, `[planner]` and `[sim]` setting that differs from its default.
pub fn changed_settings(s: &Scenario) -> Vec<String> {
    let w = &s.world;
    let mut out = Vec::new();
    let pairs = [
        ("radio", json!(w.radio), json!(RadioParams::default())),
        (
            "planner",
            json!(s.planner),
            json!(PlannerSettings::default()),
        ),
        ("sim", json!(s.sim), json!(SimSettings::default())),
    ];
    for (name, value, default) in &pairs {
        differences(name, value, default, &mut out);
    }
    out
}

fn xy(p: Point) -> [f64; 2] {
    [p.x, p.y]
}

/// The whole validated world, for `check --json`.
pub fn world_json(s: &Scenario, problems: &[String]) -> Value {
    let w = &s.world;
    let b = w.map.bounds();
    let map = match (w.map.walls(), w.map.grid()) {
        (Some(walls), _) => json!({
            "kind": "walls",
            "bounds": [xy(b.min), xy(b.max)],
            "segments": walls.iter().map(|s| [xy(s[0]), xy(s[1])]).collect::<Vec<_>>(),
        }),
        (_, Some(g)) => json!({
            "kind": "occupancy",
            "file": w.map_source.as_ref().map(|p| p.display().to_string()),
            "bounds": [xy(b.min), xy(b.max)],
            "width": g.width,
            "height": g.height,
            "resolution_m": g.resolution_m,
            "origin": xy(g.origin),
            "blocked_cells": g.occupied_count(),
        }),
        _ => json!({"kind": "none", "bounds": [xy(b.min), xy(b.max)]}),
    };
    let t = &w.team;
    json!({
        "name": w.name,
        "file": w.source.display().to_string(),
        "seed": w.seed,
        "map": map,
        "team": {
            "base": xy(t.base),
            "robots": t.robots.iter().copied().map(xy).collect::<Vec<_>>(),
            "leader": t.leader,
            "radius_m": t.radius_m,
            "max_speed_mps": t.max_speed_mps,
        },
        "requirements": {
            "confidence": w.requirements.confidence,
            "leader_rate": w.requirements.leader_rate,
            "relay_rate": w.requirements.relay_rate,
        },
        "mission": {
            "waypoints": w.mission.waypoints.iter().copied().map(xy).collect::<Vec<_>>(),
            "goal_tolerance_m": w.mission.goal_tolerance_m,
            "subtask_timeout_secs": w.mission.subtask_timeout_secs,
        },
        "radio": w.radio,
        "planner": s.planner,
        "sim": s.sim,
        "changed_settings": changed_settings(s),
        "reach_problems": problems,
    })
}

fn pt(p: relaynet::Point) -> String {
    format!("({:.2}, {:.2})", p.x, p.y)
}

/// The summary printed by `check` (without the reach line).
pub fn summary(scenario: &Scenario) -> String {
    let w = &scenario.world;
    let mut s = String::new();
    let b = w.map.bounds();
    let _ = writeln!(s, "world     {} ({})", w.name, w.source.display());
    let _ = writeln!(s, "seed      {}", w.seed);
    match (w.map.walls(), w.map.grid()) {
        (Some(walls), _) => {
            let _ = writeln!(s, "map       walls: {} segments", walls.len());
        }
        (_, Some(g)) => {
            let _ = writeln!(
                s,
                "map       occupancy grid {}: {} x {} cells at {} m, {} blocked",
                w.map_source
                    .as_ref()
                    .map_or_else(|| "(built in code)".into(), |p| p.display().to_string()),
                g.width,
                g.height,
                g.resolution_m,
                g.occupied_count()
            );
        }
        _ => {}
    }
    let _ = writeln!(
        s,
        "bounds    {} to {} ({:.2} x {:.2} m)",
        pt(b.min),
        pt(b.max),
        b.width(),
        b.height()
    );
    let t = &w.team;
    let _ = writeln!(s, "base      node 0 at {}", pt(t.base));
    let _ = writeln!(
        s,
        "team      N = {} robots, leader = node {}, radius {} m, max speed {} m/s",
        t.robots.len(),
        t.leader,
        t.radius_m,
        t.max_speed_mps
    );
    for (i, p) in t.robots.iter().enumerate() {
        let role = if i + 1 == t.leader { " (leader)" } else { "" };
        let _ = writeln!(s, "          node {} at {}{role}", i + 1, pt(*p));
    }
    if !t.spare_starts.is_empty() {
        let _ = writeln!(
            s,
            "          and {} spare starts: --robots N takes the first N, up to {}",
            t.spare_starts.len(),
            t.n_starts()
        );
    }
    let r = &w.requirements;
    let _ = writeln!(
        s,
        "require   confidence {}, leader rate {}, relay rate {}",
        r.confidence, r.leader_rate, r.relay_rate
    );
    let m = &w.mission;
    let _ = writeln!(
        s,
        "mission   {} waypoints, tolerance {} m, {} s per subtask",
        m.waypoints.len(),
        m.goal_tolerance_m,
        m.subtask_timeout_secs
    );
    for (i, p) in m.waypoints.iter().enumerate() {
        let _ = writeln!(s, "          {} at {}", i + 1, pt(*p));
    }
    let q = &w.radio;
    let _ = writeln!(
        s,
        "radio     L0 {} dBm, n {}, NLOS {} dB ({:?}, cap {} dB), fading var {} dB^2, N0 {} dBm, d_min {} m",
        q.l0_dbm,
        q.path_loss_exponent,
        q.nlos_db,
        q.shadowing,
        q.shadowing_cap_db,
        q.fading_var_db2,
        q.noise_dbm,
        q.min_distance_m
    );
    let changed = changed_settings(scenario);
    if changed.is_empty() {
        let _ = writeln!(
            s,
            "settings  every [radio], [planner] and [sim] key at its default"
        );
    } else {
        let _ = writeln!(s, "settings  {} differ from their defaults:", changed.len());
        for line in changed {
            let _ = writeln!(s, "          {line}");
        }
    }
    s
}
