//! Progress of a mission's planning on standard error: a live line on a terminal
//! (waypoint k of K and the time it has taken so far), and one line per finished subtask
//! (its outcome, time, tree nodes and restarts), on a terminal or not. Standard output
//! keeps the tables.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use relaynet::planner::PlanProgress;
use relaynet::sim::Observer;

/// Prints planning progress unless quiet.
pub struct Progress {
    /// The live line, on a terminal only.
    bar: Option<ProgressBar>,
    quiet: bool,
}

impl Progress {
    /// Progress on standard error; `quiet` prints nothing.
    pub fn new(quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} planning waypoint {msg} · {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        Self { bar, quiet }
    }

    /// Takes one event.
    pub fn on(&mut self, progress: &PlanProgress<'_>) {
        if self.quiet {
            return;
        }
        match progress {
            PlanProgress::Started {
                waypoint,
                waypoints,
            } => {
                if let Some(bar) = &self.bar {
                    bar.reset_elapsed();
                    bar.set_message(format!("{} of {waypoints}", waypoint + 1));
                }
            }
            PlanProgress::Finished { plan, waypoints } => {
                let w = &plan.stats.work;
                let line = format!(
                    "waypoint {} of {waypoints}: {} in {:.2} s ({} tree nodes, {} restarts)",
                    plan.waypoint + 1,
                    plan.outcome,
                    plan.stats.planning_time_secs,
                    w.tree_nodes,
                    w.restarts
                );
                match &self.bar {
                    Some(bar) => bar.println(line),
                    None => errln!("{line}"),
                }
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Observer for Progress {
    fn planning(&mut self, progress: &PlanProgress<'_>) {
        self.on(progress);
    }
}
