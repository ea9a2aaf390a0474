//! SIGINT and SIGTERM during `plan` and `run`: the first asks the planner to stop
//! ([`relaynet::interrupt`]), so the command writes what it finished, marked incomplete;
//! a second ends the process at once.

use relaynet::interrupt::{self, Reason};

/// Starts listening for SIGINT and SIGTERM (a thread that waits for them).
#[cfg(unix)]
pub fn listen() -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::spawn(move || {
        for signal in signals.forever() {
            let reason = if signal == SIGTERM {
                Reason::Terminate
            } else {
                Reason::Interrupt
            };
            if interrupt::request(reason) {
                std::process::exit(i32::from(reason.exit_code()));
            }
            errln!(
                "{}: stopping; what was planned is kept and written (again to quit at once)",
                reason.describe()
            );
        }
    });
    Ok(())
}

/// Without unix signals there is nothing to listen for.
#[cfg(not(unix))]
pub fn listen() -> anyhow::Result<()> {
    Ok(())
}

/// The exit code of a command whose work was stopped early, if it was.
pub fn stopped_code() -> Option<u8> {
    interrupt::requested().map(Reason::exit_code)
}
