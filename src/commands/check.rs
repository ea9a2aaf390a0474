//! `relaynet check WORLD`: validate a world file and print a short summary.

use std::fmt::Write as _;
use std::process::ExitCode;

use relaynet::world::World;

/// Arguments of `relaynet check`.
#[derive(clap::Args)]
pub struct Args {
    /// World file (TOML).
    pub file: std::path::PathBuf,
}

/// Runs the command: exit 0 with a summary, or the error (exit 2 through main).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let world = World::load(&args.file)?;
    out!("{}", summary(&world))?;
    Ok(ExitCode::SUCCESS)
}

fn pt(p: relaynet::Point) -> String {
    format!("({:.2}, {:.2})", p.x, p.y)
}

/// The summary printed by `check`.
pub fn summary(w: &World) -> String {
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
    s
}
