//! The `relaynet` command line: a thin layer over the library.

use std::process::ExitCode;

use clap::{CommandFactory as _, Parser, Subcommand};

mod commands;

/// Motion planning for robust wireless networking: plan, simulate and benchmark robot
/// teams that keep a relay network alive while a lead robot visits goals.
#[derive(Parser)]
#[command(name = "relaynet", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a world file and print a summary.
    Check(commands::check::Args),
    /// Predict one link, or print the rate profile against distance.
    Channel(commands::channel::Args),
    /// Solve robust-routing instances (eq. 5) from JSON or JSON-lines files.
    Route(commands::route::Args),
    /// Plan a mission without simulating it.
    Plan(commands::plan::Args),
    /// Plan and simulate a mission, print the Sec. IV table, write a report.
    Run(commands::run::Args),
    /// Sweep planning time over team size and required rate (Fig. 5).
    Bench(commands::bench::Args),
    /// Merge shard CSVs of `bench --shard` into one summary and plots.
    BenchMerge(commands::bench::MergeArgs),
    /// Sweep truth channels that depart from the model against open loop, re-plan and
    /// learn, over seeds: how much model error a mission tolerates.
    Mismatch(commands::mismatch::Args),
    /// List the shipped worlds (worlds/*.toml), one line each.
    Worlds(commands::worlds::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(commands::completions::CompletionsArgs),
    /// Print the manual page (or write one per subcommand with --out-dir).
    Man(commands::completions::ManArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check(args) => commands::check::run(args),
        Command::Channel(args) => commands::channel::run(args),
        Command::Route(args) => commands::route::run(args),
        Command::Plan(args) => commands::plan::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Mismatch(args) => commands::mismatch::run(args),
        Command::BenchMerge(args) => commands::bench::merge(args),
        Command::Worlds(args) => commands::worlds::run(args),
        Command::Completions(args) => commands::completions::completions(args, Cli::command()),
        Command::Man(args) => commands::completions::man(args, Cli::command()),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {}", message(&err));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes joined by `: `, each said once: an error whose text already
/// holds its source's (`path: No such file…`) does not get the source again.
fn message(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if text.is_empty() || out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
