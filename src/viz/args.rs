//! Where a recording goes: the `--save/--spawn/--connect/--no-viz` flags, in the style of
//! rerun's own `RerunArgs`, and the code that opens the matching stream.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rerun::sink::{FileSink, GrpcSink, LogSink};

use super::{RERUN_VERSION, Recorder, RecorderSettings, VizError};

/// How long `--spawn` waits for the viewer it started to listen before going on without
/// it. A viewer takes about a second; one that cannot open a window exits sooner.
pub const SPAWN_WAIT: Duration = Duration::from_secs(10);

/// How long `--connect` waits for the viewer to accept a connection.
pub const CONNECT_WAIT: Duration = Duration::from_secs(2);

/// A sink that [`VizArgs::open`] left out, and why; the run goes on without it. Its text
/// is one sentence with the way out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VizWarning {
    /// `--spawn` started a viewer that exited, or did not listen in time.
    #[error(
        "--spawn: the Rerun viewer {what}{display}, so nothing is streamed to it; \
         record to a file with --save FILE.rrd and open it later, or start `rerun --web-viewer` \
         (it serves the viewer to a browser) and stream to it with --connect"
    )]
    ViewerDidNotStart {
        /// What happened: `exited with status 1`, `did not listen on port 9876 within 10 s`.
        what: String,
        /// A hint when no display is set.
        display: String,
    },
    /// `--connect` found nothing listening at the URL.
    #[error(
        "--connect {url}: no Rerun viewer answered, so the recording goes nowhere; start one \
         first (`rerun`, or `rerun --web-viewer` for a browser), or record to a file with \
         --save FILE.rrd"
    )]
    NoViewer {
        /// The URL given.
        url: String,
    },
}

/// What [`VizArgs::open`] opened: the recorder, unless no sink is left, and the sinks it
/// left out.
pub struct Opened {
    /// The recorder over every sink that could be opened.
    pub recorder: Option<Recorder>,
    /// The sinks left out; the command should print them.
    pub warnings: Vec<VizWarning>,
}

/// The viewer's default gRPC endpoint (`rerun` listens there unless told otherwise).
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Recording flags shared by `relaynet run` and `relaynet plan`.
///
/// With none of `--save`, `--spawn`, `--connect`, the command's default applies (for `run`,
/// a file beside its report). `--save` may be combined with `--spawn` or `--connect`.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct VizArgs {
    /// Save the Rerun recording to FILE.rrd (open it with `scripts/view.sh FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,

    /// Start a Rerun viewer and stream the recording to it live (a viewer that does not
    /// start, e.g. without a display, is reported and the run goes on without it).
    #[arg(long)]
    pub spawn: bool,

    /// Port of the viewer that --spawn starts [default: 9876]; a viewer already listening
    /// there is reused.
    #[arg(long, value_name = "PORT", requires = "spawn")]
    pub viewer_port: Option<u16>,

    /// Stream the recording to a running Rerun viewer (default URL
    /// rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,

    /// Record nothing.
    #[arg(long, conflicts_with_all = ["save", "spawn", "connect"])]
    pub no_viz: bool,

    /// Also record the RRT of every subtask, projected on the leader (`world/tree`; large).
    #[arg(long)]
    pub record_tree: bool,
}

/// Where [`VizArgs::open`] sends the recording.
#[derive(Clone, Debug, PartialEq)]
pub enum SinkPlan {
    /// No recording.
    Off,
    /// Some of: a file, a spawned viewer, a running viewer.
    Sinks {
        /// The `.rrd` file, if any.
        save: Option<PathBuf>,
        /// Spawn a viewer.
        spawn: bool,
        /// Connect to a viewer at this URL.
        connect: Option<String>,
    },
}

impl VizArgs {
    /// Resolves the flags against the command's default file: `default_path` is used when
    /// no sink was named (pass `None` for commands that record only on request).
    pub fn sink_plan(&self, default_path: Option<&Path>) -> SinkPlan {
        if self.no_viz {
            return SinkPlan::Off;
        }
        let save = self.save.clone().or_else(|| {
            (!self.spawn && self.connect.is_none())
                .then(|| default_path.map(Path::to_path_buf))
                .flatten()
        });
        if save.is_none() && !self.spawn && self.connect.is_none() {
            return SinkPlan::Off;
        }
        SinkPlan::Sinks {
            save,
            spawn: self.spawn,
            connect: self.connect.clone(),
        }
    }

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

/// The default recording of `relaynet run`: `runs/<world file stem>-seed<S>/recording.rrd`.
pub fn default_recording_path(world_file: &Path, seed: u64) -> PathBuf {
    let stem = world_file
        .file_stem()
        .map_or_else(|| "world".into(), |s| s.to_string_lossy());
    PathBuf::from("runs")
        .join(format!("{stem}-seed{seed}"))
        .join("recording.rrd")
}

/// How to open a recording, for commands to print.
pub fn open_hint(path: &Path) -> String {
    format!(
        "recording: {} (open it with `scripts/view.sh {}`, or `rerun {}` with rerun-sdk=={RERUN_VERSION})",
        path.display(),
        path.display(),
        path.display()
    )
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

/// The port `rerun` listens on unless told otherwise.
pub const DEFAULT_VIEWER_PORT: u16 = 9876;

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
    fn default_path_applies_only_without_a_sink() {
        let default = Path::new("runs/w-seed1/recording.rrd");
        let none = parse(&[]).unwrap();
        assert_eq!(
            none.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: Some(default.to_path_buf()),
                spawn: false,
                connect: None
            }
        );
        assert_eq!(none.sink_plan(None), SinkPlan::Off);
        let spawn = parse(&["--spawn"]).unwrap();
        assert_eq!(
            spawn.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: None,
                spawn: true,
                connect: None
            }
        );
        let save = parse(&["--save", "x.rrd", "--spawn"]).unwrap();
        assert_eq!(
            save.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: Some("x.rrd".into()),
                spawn: true,
                connect: None
            }
        );
    }

    #[test]
    fn default_recording_sits_in_runs_by_world_and_seed() {
        assert_eq!(
            default_recording_path(Path::new("worlds/levine.toml"), 7),
            Path::new("runs/levine-seed7/recording.rrd")
        );
    }

    #[test]
    fn connect_takes_an_optional_url() {
        assert_eq!(
            parse(&["--connect"]).unwrap().connect.as_deref(),
            Some(DEFAULT_CONNECT_URL)
        );
        assert_eq!(
            parse(&["--connect", "rerun+http://127.0.0.1:1234/proxy"])
                .unwrap()
                .connect
                .as_deref(),
            Some("rerun+http://127.0.0.1:1234/proxy")
        );
    }

    #[test]
    fn no_viz_records_nothing_and_excludes_sinks() {
        let off = parse(&["--no-viz"]).unwrap();
        assert_eq!(off.sink_plan(Some(Path::new("a.rrd"))), SinkPlan::Off);
        assert!(parse(&["--no-viz", "--save", "a.rrd"]).is_err());
        assert!(parse(&["--no-viz", "--spawn"]).is_err());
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
