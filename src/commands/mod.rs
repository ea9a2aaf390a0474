//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<ExitCode>`;
//! an `Err` is bad input or I/O and exits 2.

pub mod bench;
pub mod channel;
pub mod check;
pub mod plan;
pub mod route;
pub mod run;

use std::path::Path;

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
