//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<ExitCode>`;
//! an `Err` is bad input or I/O and exits 2.

pub mod bench;
pub mod channel;
pub mod check;
pub mod plan;
pub mod route;
pub mod run;
