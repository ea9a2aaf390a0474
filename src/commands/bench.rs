//! `relaynet bench` and `relaynet bench-merge`. SKELETON: filled in by its owner.

use std::process::ExitCode;

/// Arguments of `relaynet bench`.
#[derive(clap::Args)]
pub struct Args {
    /// World file.
    pub world: std::path::PathBuf,
}

/// Arguments of `relaynet bench-merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard CSVs.
    pub files: Vec<std::path::PathBuf>,
}

/// Runs the sweep.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "relaynet bench is not implemented yet ({})",
        args.world.display()
    )
}

/// Merges shards.
pub fn merge(args: MergeArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "relaynet bench-merge is not implemented yet ({} files)",
        args.files.len()
    )
}
