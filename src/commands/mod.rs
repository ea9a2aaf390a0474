//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<ExitCode>`;
//! an `Err` is bad input or I/O and exits 2.
//!
//! Commands print through `outln!` and `errln!`, never `println!`: a reader that goes
//! away (`relaynet run … | head`) ends the output quietly, as with Unix tools, and the
//! command still writes its files and exits with its own code.

/// `writeln!` to standard output through `stdout()`; an `io::Result` (a closed pipe is not
/// an error).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!($crate::commands::stdout(), $($arg)*)
    }};
}

/// `write!` to standard output through `stdout()`.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!($crate::commands::stdout(), $($arg)*)
    }};
}

/// `eprintln!` that never panics: a closed standard error loses the line.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

pub mod bench;
pub mod channel;
pub mod check;
pub mod completions;
pub mod mismatch;
pub mod plan;
pub mod progress;
pub mod route;
pub mod run;
pub mod signals;
pub mod values;
pub mod worlds;

use relaynet::planner::Preset;
use relaynet::scenario::Scenario;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a write to standard output found the pipe closed.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Standard output that treats a closed pipe as the end of the output: the write and all
/// later ones succeed and are dropped, so no command panics or fails on `| head`.
pub struct Stdout(std::io::Stdout);

/// The process's [`Stdout`].
pub fn stdout() -> Stdout {
    Stdout(std::io::stdout())
}

impl Stdout {
    fn quiet<T>(&self, result: std::io::Result<T>, done: T) -> std::io::Result<T> {
        match result {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                STDOUT_CLOSED.store(true, Ordering::Relaxed);
                Ok(done)
            }
            other => other,
        }
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if STDOUT_CLOSED.load(Ordering::Relaxed) {
            return Ok(buf.len());
        }
        let result = self.0.write(buf);
        self.quiet(result, buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if STDOUT_CLOSED.load(Ordering::Relaxed) {
            return Ok(());
        }
        let result = self.0.flush();
        self.quiet(result, ())
    }
}

/// `-`: the output path that means standard output.
pub fn is_stdout(path: &Path) -> bool {
    path == Path::new("-")
}

/// One sentence for a file that could not be written: what it is, where, and why, with
/// the common causes said in words.
pub fn write_error(what: &str, path: &Path, err: &std::io::Error) -> anyhow::Error {
    let why = match err.kind() {
        std::io::ErrorKind::NotFound => match path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => {
                format!("the folder {} does not exist", dir.display())
            }
            _ => err.to_string(),
        },
        std::io::ErrorKind::IsADirectory => "it is a folder".to_owned(),
        _ => err.to_string(),
    };
    anyhow::anyhow!("cannot write {what} {}: {why}", path.display())
}

/// One sentence for a file that could not be read.
pub fn read_error(what: &str, path: &Path, err: &std::io::Error) -> anyhow::Error {
    let why = match err.kind() {
        std::io::ErrorKind::NotFound => "no such file".to_owned(),
        _ => err.to_string(),
    };
    anyhow::anyhow!("cannot read {what} {}: {why}", path.display())
}

/// Loads a world file; `--preset` replaces its `[planner] preset` (its explicit keys
/// still win).
pub fn load_scenario(path: &Path, preset: Option<Preset>) -> anyhow::Result<Scenario> {
    let scenario = Scenario::load(path)?;
    match preset {
        None => Ok(scenario),
        Some(p) => scenario.with_preset(p).map_err(|e| {
            anyhow::anyhow!(
                "{}: --preset {p}: the file's [planner] keys over it fail: {e}",
                path.display()
            )
        }),
    }
}

/// `--robots N` and `--leader-rate A`: the team and the leader's requirement over the
/// world's, for `plan`, `run`, `check` and `mismatch`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct TeamArgs {
    /// The team of the first N robot starts (the world's `[team] robots`, spare starts
    /// included), with robot N as the leader (as `relaynet bench --robots N` does).
    #[arg(long, value_name = "N", value_parser = values::at_least_one)]
    pub robots: Option<usize>,
    /// The leader's required rate a_min, in place of the world's
    /// `[requirements] leader_rate`.
    #[arg(long, value_name = "A", allow_negative_numbers = true, value_parser = values::rate)]
    pub leader_rate: Option<f64>,
}

impl TeamArgs {
    /// Sets the team and the leader's rate of `scenario`, loaded from `file`.
    pub fn apply(&self, scenario: &mut Scenario, file: &Path) -> anyhow::Result<()> {
        if let Some(n) = self.robots {
            scenario
                .world
                .keep_first_robots(n)
                .map_err(|e| anyhow::anyhow!("{}: --robots {n}: {e}", file.display()))?;
        }
        if let Some(a) = self.leader_rate {
            scenario.world.requirements.leader_rate = a;
        }
        Ok(())
    }
}

/// The line that says which planner ran: the preset and the keys set over it.
pub fn planner_line(preset: Preset, overrides: &[String]) -> String {
    if overrides.is_empty() {
        format!("planner: preset {preset}, no keys set over it")
    } else {
        format!(
            "planner: preset {preset}, keys set over it: {}",
            overrides.join(", ")
        )
    }
}
