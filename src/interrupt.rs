//! A request to stop long work early (Ctrl-C, or a scheduler's SIGTERM).
//!
//! The command line turns SIGINT and SIGTERM into [`request`]; the planner checks
//! [`requested`] between RRT iterations and ends the subtask it is in as
//! [`SubtaskOutcome::Interrupted`](crate::planner::SubtaskOutcome::Interrupted), so the
//! mission stops there and what was planned is kept, reported as incomplete. The flag is
//! process-wide because a signal is; a library user that never requests a stop pays one
//! relaxed atomic load per iteration.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: no request; otherwise the reason ([`Reason`] as a number).
static REQUESTED: AtomicU8 = AtomicU8::new(0);

/// Why work was asked to stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM (e.g. a scheduler ending a job).
    Terminate,
}

impl Reason {
    /// The conventional exit status of a process ended by this signal (128 + its number).
    pub fn exit_code(self) -> u8 {
        match self {
            Reason::Interrupt => 130,
            Reason::Terminate => 143,
        }
    }

    /// The signal, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Reason::Interrupt => "interrupted (SIGINT)",
            Reason::Terminate => "terminated (SIGTERM)",
        }
    }
}

/// Asks all long work to stop; returns whether a stop had already been asked for.
pub fn request(reason: Reason) -> bool {
    let code = match reason {
        Reason::Interrupt => 1,
        Reason::Terminate => 2,
    };
    REQUESTED.swap(code, Ordering::SeqCst) != 0
}

/// The reason of a pending request to stop, if any.
pub fn requested() -> Option<Reason> {
    match REQUESTED.load(Ordering::Relaxed) {
        0 => None,
        1 => Some(Reason::Interrupt),
        _ => Some(Reason::Terminate),
    }
}

/// Withdraws a request (tests; a long-running host that handled it).
pub fn clear() {
    REQUESTED.store(0, Ordering::SeqCst);
}
