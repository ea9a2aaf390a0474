//! Where a recording goes: the `--save/--spawn/--connect/--no-viz` flags, in the style of
//! rerun's own `RerunArgs`, and the code that opens the matching stream.

use std::path::{Path, PathBuf};

use rerun::sink::{FileSink, GrpcSink, LogSink};

use super::{RERUN_VERSION, Recorder, RecorderSettings, VizError};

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

    /// Start a Rerun viewer and stream the recording to it live.
    #[arg(long)]
    pub spawn: bool,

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

    /// Opens the recording the flags ask for: `Ok(None)` with `--no-viz` (or no sink and no
    /// default). Creates the parent folder of the file. A missing viewer binary with
    /// `--spawn` is [`VizError::ViewerNotFound`], whose message says how to install one.
    pub fn open(&self, default_path: Option<&Path>) -> Result<Option<Recorder>, VizError> {
        let settings = RecorderSettings {
            record_tree: self.record_tree,
            ..Default::default()
        };
        match self.sink_plan(default_path) {
            SinkPlan::Off => Ok(None),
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
                    sinks.push(Box::new(grpc_sink(&spawn_viewer(find_viewer())?)?));
                }
                if let Some(url) = &connect {
                    sinks.push(Box::new(grpc_sink(url)?));
                }
                let rec = if sinks.len() == 1 {
                    // A single sink keeps that sink's own batching defaults.
                    let sink = sinks.pop().ok_or(VizError::NoSink)?;
                    builder().set_sinks(vec![sink])?
                } else {
                    builder().set_sinks(sinks)?
                };
                Ok(Some(Recorder::new(rec, settings, save)))
            }
        }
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

/// Starts the viewer `executable` (or reuses one already listening on the default port)
/// and returns the URL to stream to; `None` (none found) is [`VizError::ViewerNotFound`].
fn spawn_viewer(executable: Option<PathBuf>) -> Result<String, VizError> {
    let executable = executable.ok_or_else(|| VizError::ViewerNotFound {
        hint: install_hint(),
    })?;
    let opts = rerun::SpawnOptions {
        executable_path: Some(executable.to_string_lossy().into_owned()),
        ..Default::default()
    };
    let info = rerun::spawn(&opts).map_err(|err| match err {
        rerun::SpawnError::ExecutableNotFoundInPath { .. }
        | rerun::SpawnError::ExecutableNotFound { .. } => VizError::ViewerNotFound {
            hint: install_hint(),
        },
        other => VizError::Spawn(Box::new(other)),
    })?;
    Ok(format!("rerun+http://127.0.0.1:{}/proxy", info.port))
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
    }

    #[test]
    fn spawn_without_a_viewer_says_how_to_install_one() {
        let err = spawn_viewer(None).unwrap_err();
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
