//! The routes from the base that the `chain` sampler may lay the relay chain along, for
//! each waypoint of a world's mission, with eq. (5)'s a_Δ at the chain configuration at
//! the waypoint, and the ones (`*`) a mission's subtask searches along with
//! `[planner] chain_routes = K` (`--routes K`, default 3 as in the planner): the
//! shortest, and the best when it has 0.01 more a_Δ.
//!
//! The team is the world's, or, as `relaynet bench` builds it, its first N robots with
//! the leader ℓ = N at a_ℓ,min = RATE:
//!
//! ```sh
//! cargo run --release --example routes -- worlds/benchmark.toml --robots 4 --rate 0.31
//! ```

use anyhow::{Result, bail};
use clap::Parser;
use relaynet::planner::Planner;
use relaynet::scenario::Scenario;

#[derive(Parser)]
#[command(about = "The chain's routes to each waypoint and their a_Δ")]
struct Args {
    /// World file (TOML).
    world: std::path::PathBuf,
    /// Use the first N robots, the leader being robot N (as `relaynet bench` does).
    #[arg(long)]
    robots: Option<usize>,
    /// The leader's rate a_ℓ,min (default: the world's).
    #[arg(long)]
    rate: Option<f64>,
    /// Routes to score per waypoint (`[planner] chain_routes`, default 3).
    #[arg(long, default_value_t = 3)]
    routes: usize,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let Scenario {
        mut world,
        mut planner,
        ..
    } = Scenario::load(&args.world)?;
    if let Some(n) = args.robots {
        world
            .keep_first_robots(n)
            .map_err(|e| anyhow::anyhow!("--robots {n}: {e}"))?;
    }
    if let Some(rate) = args.rate {
        world.requirements.leader_rate = rate;
    }
    if args.routes == 0 {
        bail!("--routes 0: at least 1 (the shortest path) is needed");
    }
    planner.chain_routes = args.routes;
    let mut planner = Planner::try_new(&world, &planner)?;
    let start = world.team.robots.clone();
    for (w, &goal) in world.mission.waypoints.iter().enumerate() {
        let choices = planner.chain_route_choices(goal);
        let taken: Vec<usize> = planner
            .chain_route_options(goal, &start)
            .iter()
            .map(|(_, k)| *k)
            .collect();
        println!("waypoint {} at ({:.1}, {:.1}):", w + 1, goal.x, goal.y);
        for (k, c) in choices.iter().enumerate() {
            let mark = if taken.contains(&k) { '*' } else { ' ' };
            let corners: Vec<String> = c.gamma[1..c.gamma.len().saturating_sub(1)]
                .iter()
                .map(|p| format!("({:.1},{:.1})", p.x, p.y))
                .collect();
            println!(
                " {mark} route {k}: a_delta = {:+.4}, {:.1} m, corners {}",
                c.a_delta,
                relaynet::planner::polyline::polyline_length(&c.gamma),
                corners.join(" ")
            );
        }
    }
    Ok(())
}
