//! Opening the recording the flags ask for: a file, a viewer this process starts, a
//! running viewer.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rerun::sink::{FileSink, GrpcSink, LogSink};

use super::args::{
    CONNECT_WAIT, DEFAULT_VIEWER_PORT, Opened, SPAWN_WAIT, SinkPlan, VizArgs, VizWarning,
};
use super::{RERUN_VERSION, Recorder, RecorderSettings, VizError};

impl VizArgs {
    /// Opens the recording the flags ask for: no recorder with `--no-viz` (or no sink and
    /// no default). Creates the parent folder of the file. A missing viewer binary with
    /// `--spawn` is [`VizError::ViewerNotFound`], whose message says how to install one; a
    /// viewer that does not start within [`SPAWN_WAIT`], or nothing listening at the
    /// `--connect` URL, leaves that sink out with a [`VizWarning`].
    pub fn open(&self, default_path: Option<&Path>) -> Result<Opened, VizError> {
        let settings = RecorderSettings {
            record_tree: self.record_tree,
            ..Default::default()
        };
        let mut warnings = Vec::new();
        let recorder = match self.sink_plan(default_path) {
            SinkPlan::Off => None,
            SinkPlan::Sinks {
                save,
                spawn,
                connect,
            } => {
                let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
                if let Some(path) = &save {
                    create_parent(path)?;
                    sinks.push(Box::new(FileSink::new(path).map_err(|source| {
                        VizError::CreateFile {
                            path: path.clone(),
                            source: Box::new(source),
                        }
                    })?));
                }
                if spawn {
                    let port = self.viewer_port.unwrap_or(DEFAULT_VIEWER_PORT);
                    match spawn_viewer(find_viewer(), port, SPAWN_WAIT)? {
                        Ok(url) => sinks.push(Box::new(grpc_sink(&url)?)),
                        Err(warning) => warnings.push(warning),
                    }
                }
                if let Some(url) = &connect {
                    // A sink that never connects would block the run once its queue is
                    // full: it is left out.
                    let sink = grpc_sink(url)?;
                    if answers(url, CONNECT_WAIT) {
                        sinks.push(Box::new(sink));
                    } else {
                        warnings.push(VizWarning::NoViewer { url: url.clone() });
                    }
                }
                match sinks.len() {
                    0 => None,
                    1 => {
                        // A single sink keeps that sink's own batching defaults.
                        let sink = sinks.pop().ok_or(VizError::NoSink)?;
                        Some(Recorder::new(
                            builder().set_sinks(vec![sink])?,
                            settings,
                            save,
                        ))
                    }
                    _ => Some(Recorder::new(builder().set_sinks(sinks)?, settings, save)),
                }
            }
        };
        Ok(Opened { recorder, warnings })
    }
}

/// The stream builder every sink shares. Enabled explicitly: the flags, not the `RERUN`
/// environment variable, decide.
pub(crate) fn builder() -> rerun::RecordingStreamBuilder {
    rerun::RecordingStreamBuilder::new("relaynet").enabled(true)
}

fn create_parent(path: &Path) -> Result<(), VizError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|source| VizError::CreateDir {
                path: dir.to_path_buf(),
                source,
            })
        }
        _ => Ok(()),
    }
}

fn grpc_sink(url: &str) -> Result<GrpcSink, VizError> {
    let uri = url
        .parse::<rerun::external::re_uri::ProxyUri>()
        .map_err(|err| VizError::BadUrl {
            url: url.to_owned(),
            reason: err.to_string(),
        })?;
    Ok(GrpcSink::new(uri))
}

/// The install hint of a missing viewer.
pub(crate) fn install_hint() -> String {
    format!(
        "install the matching viewer with `pip install rerun-sdk=={RERUN_VERSION}` (or run \
         `scripts/view.sh`, which installs it into .venv-rerun/), or record to a file with \
         --save FILE.rrd and open it later"
    )
}

/// Finds a `rerun` executable: on `PATH`, else the project's `.venv-rerun/bin/rerun`
/// (relative to the working directory, then to the source tree).
pub fn find_viewer() -> Option<PathBuf> {
    let on_path = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join("rerun"))
            .find(|candidate| is_executable(candidate))
    });
    on_path.or_else(|| {
        [
            PathBuf::from(".venv-rerun/bin/rerun"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-rerun/bin/rerun"),
        ]
        .into_iter()
        .find(|candidate| is_executable(candidate))
    })
}

fn is_executable(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        path.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        path.is_file()
    }
}

/// Whether something accepts a TCP connection at the host and port of the viewer URL
/// `url` within `wait`.
fn answers(url: &str, wait: Duration) -> bool {
    use std::net::ToSocketAddrs as _;
    let Ok(uri) = url.parse::<rerun::external::re_uri::ProxyUri>() else {
        return false;
    };
    let host = uri.origin.format_host();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let Ok(addrs) = (host, uri.origin.port).to_socket_addrs() else {
        return false;
    };
    addrs
        .into_iter()
        .any(|addr| std::net::TcpStream::connect_timeout(&addr, wait).is_ok())
}

/// Whether process `pid`, a child of this one, has exited, and how (reaping it).
#[cfg(unix)]
fn exited(pid: u32) -> Option<String> {
    let mut status = 0;
    // SAFETY: waitpid with WNOHANG on our own child only reads its state into `status`.
    let r = unsafe { libc::waitpid(pid as libc::pid_t, &mut status, libc::WNOHANG) };
    if r == pid as libc::pid_t {
        Some(if libc::WIFEXITED(status) {
            format!("exited with status {}", libc::WEXITSTATUS(status))
        } else {
            format!("was killed by signal {}", libc::WTERMSIG(status))
        })
    } else {
        None
    }
}

#[cfg(not(unix))]
fn exited(_pid: u32) -> Option<String> {
    None
}

/// Why a viewer could not show a window, when that is plain from the environment.
fn display_hint() -> String {
    let unset = |v: &str| std::env::var_os(v).is_none_or(|s| s.is_empty());
    if cfg!(target_os = "linux") && unset("DISPLAY") && unset("WAYLAND_DISPLAY") {
        " (no display: DISPLAY and WAYLAND_DISPLAY are unset)".to_owned()
    } else {
        String::new()
    }
}

/// Starts the viewer `executable` on `port` (or reuses one already listening there) and
/// waits up to `wait` for it to listen: `Ok(Ok(url))` to stream to, or `Ok(Err(warning))`
/// when it exited or did not listen in time. `None` (none found) is
/// [`VizError::ViewerNotFound`].
fn spawn_viewer(
    executable: Option<PathBuf>,
    port: u16,
    wait: Duration,
) -> Result<Result<String, VizWarning>, VizError> {
    let executable = executable.ok_or_else(|| VizError::ViewerNotFound {
        hint: install_hint(),
    })?;
    let opts = rerun::SpawnOptions {
        executable_path: Some(executable.to_string_lossy().into_owned()),
        port,
        ..Default::default()
    };
    let info = rerun::spawn(&opts).map_err(|err| match err {
        rerun::SpawnError::ExecutableNotFoundInPath { .. }
        | rerun::SpawnError::ExecutableNotFound { .. } => VizError::ViewerNotFound {
            hint: install_hint(),
        },
        other => VizError::Spawn(Box::new(other)),
    })?;
    let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
    let Some(pid) = info.child_pid else {
        // A viewer was already listening there.
        return Ok(Ok(url));
    };
    let start = Instant::now();
    loop {
        if let Some(how) = exited(pid) {
            return Ok(Err(VizWarning::ViewerDidNotStart {
                what: how,
                display: display_hint(),
            }));
        }
        if answers(&url, Duration::from_millis(200)) {
            return Ok(Ok(url));
        }
        if start.elapsed() >= wait {
            return Ok(Err(VizWarning::ViewerDidNotStart {
                what: format!(
                    "did not listen on port {} within {} s",
                    info.port,
                    wait.as_secs_f64()
                ),
                display: display_hint(),
            }));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        viz: VizArgs,
    }

    fn parse(args: &[&str]) -> Result<VizArgs, clap::Error> {
        Cli::try_parse_from(std::iter::once("relaynet").chain(args.iter().copied())).map(|c| c.viz)
    }

    #[test]
    fn bad_connect_url_is_an_error_not_a_panic() {
        let args = parse(&["--connect", "not a url"]).unwrap();
        assert!(matches!(args.open(None), Err(VizError::BadUrl { .. })));
        assert!(parse(&["--viewer-port", "1234"]).is_err(), "needs --spawn");
    }

    #[test]
    fn spawn_without_a_viewer_says_how_to_install_one() {
        let err = spawn_viewer(None, DEFAULT_VIEWER_PORT, SPAWN_WAIT).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, VizError::ViewerNotFound { .. }), "{msg}");
        assert!(
            msg.contains(&format!("pip install rerun-sdk=={RERUN_VERSION}")),
            "{msg}"
        );
        assert!(msg.contains("scripts/view.sh"), "{msg}");
    }

    #[test]
    fn install_hint_names_the_matching_version() {
        assert!(install_hint().contains(&format!("rerun-sdk=={RERUN_VERSION}")));
    }
}
