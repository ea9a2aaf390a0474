//! `relaynet completions SHELL` and `relaynet man`: shell completions and manual pages
//! generated from the command line's own definition, so they always match `--help`.

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `relaynet completions`.
#[derive(clap::Args)]
#[command(after_long_help = "\
Install, for example:
  bash: relaynet completions bash > ~/.local/share/bash-completion/completions/relaynet
  zsh:  relaynet completions zsh > ~/.zfunc/_relaynet   (with fpath+=~/.zfunc in ~/.zshrc)
  fish: relaynet completions fish > ~/.config/fish/completions/relaynet.fish")]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Arguments of `relaynet man`.
#[derive(clap::Args)]
pub struct ManArgs {
    /// Write relaynet.1 and one page per subcommand (relaynet-run.1, ...) into this
    /// folder instead of printing relaynet.1 on standard output.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
}

/// Prints the completion script of `cmd` for the shell.
pub fn completions(args: CompletionsArgs, mut cmd: clap::Command) -> anyhow::Result<ExitCode> {
    let mut out = super::stdout();
    clap_complete::generate(args.shell, &mut cmd, "relaynet", &mut out);
    Ok(ExitCode::SUCCESS)
}

/// Prints (or writes) the manual pages of `cmd`.
pub fn man(args: ManArgs, cmd: clap::Command) -> anyhow::Result<ExitCode> {
    match args.out_dir {
        None => {
            let mut page = Vec::new();
            clap_mangen::Man::new(cmd).render(&mut page)?;
            out!("{}", String::from_utf8_lossy(&page))?;
        }
        Some(dir) => {
            std::fs::create_dir_all(&dir)
                .map_err(|e| super::write_error("the manual pages to", &dir, &e))?;
            clap_mangen::generate_to(cmd, &dir)
                .map_err(|e| super::write_error("the manual pages to", &dir, &e))?;
            let mut pages: Vec<PathBuf> = std::fs::read_dir(&dir)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "1"))
                .collect();
            pages.sort();
            for p in pages {
                outln!("wrote {}", p.display())?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
