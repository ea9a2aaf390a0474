//! The slack a_Δ of eq. (5) at given team configurations: how much rate margin the best
//! routing α leaves the leader (and the relays) with probability ε there. A negative
//! a_Δ means no α is reliable at that configuration (x ∈ X_inf, eq. 6).
//!
//! The team is the world's, or, as `relaynet bench` builds it, its first N robots with
//! the leader ℓ = N at a_ℓ,min = RATE:
//!
//! ```sh
//! cargo run --release --example slack -- worlds/benchmark.toml --robots 5 --rate 0.41 \
//!     "8.2,1.0; 16.5,1.0; 24.8,1.0; 32.8,1.2; 33,10"
//! ```
//!
//! Each configuration lists every robot's `x,y` in metres, robot 1 first, separated by
//! `;`. eq. (5) is solved with the world's planner routing settings.

use anyhow::{Context, Result, bail};
use clap::Parser;
use nalgebra::DMatrix;
use relaynet::planner::validity::{NetworkOracle, WorldNetwork};
use relaynet::scenario::Scenario;

#[derive(Parser)]
#[command(about = "The slack a_Δ of eq. (5) at given team configurations")]
struct Args {
    /// World file (TOML).
    world: std::path::PathBuf,
    /// Use the first N robots, the leader being robot N (as `relaynet bench` does).
    #[arg(long)]
    robots: Option<usize>,
    /// The leader's rate a_ℓ,min (default: the world's).
    #[arg(long)]
    rate: Option<f64>,
    /// Configurations: "x1,y1; x2,y2; ..." with one point per robot.
    #[arg(required = true)]
    configs: Vec<String>,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let Scenario {
        mut world, planner, ..
    } = Scenario::load(&args.world)?;
    if let Some(n) = args.robots {
        world
            .keep_first_robots(n)
            .map_err(|e| anyhow::anyhow!("--robots {n}: {e}"))?;
    }
    if let Some(rate) = args.rate {
        world.requirements.leader_rate = rate;
    }
    let n = world.team.robots.len();
    let mut net = WorldNetwork::new(&world, planner.routing, planner.routing_settings.clone());
    let n1 = net.n_nodes();
    let mut alpha = DMatrix::zeros(n1, n1);
    for conf in &args.configs {
        let x: Vec<f64> = conf
            .split([';', ','])
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("configuration {conf:?}: not a list of numbers"))?;
        if x.len() != 2 * n {
            bail!(
                "configuration {conf:?}: {} numbers, expected {} (x, y of {n} robots)",
                x.len(),
                2 * n
            );
        }
        net.load(&x);
        let a_delta = net.solve(&mut alpha);
        println!("a_delta = {a_delta:+.4}  at  {conf}");
    }
    Ok(())
}
