//! `relaynet run`. SKELETON: filled in by its owner.

use std::process::ExitCode;

/// Arguments of `relaynet run`.
#[derive(clap::Args)]
pub struct Args {
    /// Input file.
    pub file: std::path::PathBuf,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "relaynet run is not implemented yet ({})",
        args.file.display()
    )
}
