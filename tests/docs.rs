//! The documentation keeps up with the code: worlds/README.md documents every settings key
//! and no key that does not exist, and every flag of `relaynet --help` is in the README's
//! command table.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use relaynet::planner::PlannerSettings;
use relaynet::radio::RadioParams;
use relaynet::sim::SimSettings;
use serde_json::Value;

fn read(path: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every key of a settings table as `(table, key)`, nested tables dotted
/// (`("sim.truth", "fading_correlation")`), read off the struct's serialised default so
/// that a new field shows up here without a list to update.
fn keys(table: &str, value: &Value, out: &mut Vec<(String, String)>) {
    if let Value::Object(map) = value {
        for (key, v) in map {
            out.push((table.to_owned(), key.clone()));
            if v.is_object() {
                keys(&format!("{table}.{key}"), v, out);
            }
        }
    }
}

/// One `[[sim.faults]]` entry, whose keys the default (no faults) does not show.
fn one_fault() -> Value {
    serde_json::to_value(relaynet::sim::FaultSpec {
        robot: 1,
        at_secs: 0.0,
        kind: Default::default(),
    })
    .unwrap()
}

/// worlds/README.md's `### ...` sections by the tables their headings name:
/// "### `[sim.truth]` (...)" → "sim.truth".
fn sections(text: &str) -> BTreeMap<String, String> {
    let mut out: BTreeMap<String, String> = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(heading) = line.strip_prefix("### ") {
            current = heading
                .split_once("`[")
                .and_then(|(_, rest)| rest.split_once("]`"))
                .map(|(table, _)| table.to_owned());
            continue;
        }
        if line.starts_with("## ") {
            current = None;
        }
        if let Some(table) = &current {
            let body = out.entry(table.clone()).or_default();
            body.push_str(line);
            body.push('\n');
        }
    }
    out
}

#[test]
fn worlds_readme_documents_every_settings_key() {
    let text = read("worlds/README.md");
    let sections = sections(&text);
    let mut all = Vec::new();
    keys(
        "radio",
        &serde_json::to_value(RadioParams::default()).unwrap(),
        &mut all,
    );
    keys(
        "planner",
        &serde_json::to_value(PlannerSettings::default()).unwrap(),
        &mut all,
    );
    keys(
        "sim",
        &serde_json::to_value(SimSettings::default()).unwrap(),
        &mut all,
    );
    keys("sim.faults", &one_fault(), &mut all);
    assert!(all.len() > 40, "only {} keys found", all.len());
    let mut missing = Vec::new();
    for (table, key) in &all {
        // A key belongs to the section of its table, or of the nearest enclosing table
        // that has one (`[planner.routing_settings]` is described under `[planner]`).
        let mut t = table.as_str();
        let section = loop {
            if let Some(s) = sections.get(t) {
                break Some(s);
            }
            match t.rsplit_once('.') {
                Some((parent, _)) => t = parent,
                None => break None,
            }
        };
        // A nested table may instead have a section of its own (`### `[sim.truth]``).
        let documented = section.is_some_and(|s| s.contains(&format!("`{key}`")))
            || sections.contains_key(&format!("{table}.{key}"));
        if !documented {
            missing.push(format!("[{table}] {key}"));
        }
    }
    assert!(
        missing.is_empty(),
        "worlds/README.md does not document {} key(s): {}",
        missing.len(),
        missing.join(", ")
    );
}

/// The keys a settings section's table rows name: the backticked words of each row's first
/// cell (`| `tol_gap_abs`, `tol_gap_rel` | ...`).
fn documented_keys(section: &str) -> Vec<String> {
    section
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|rest| rest.split_once(" |").map(|(cell, _)| format!("`{cell}")))
        .flat_map(|cell| {
            cell.split('`')
                .skip(1)
                .step_by(2)
                .map(str::to_owned)
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn worlds_readme_documents_no_key_that_does_not_exist() {
    let text = read("worlds/README.md");
    let sections = sections(&text);
    let mut all = Vec::new();
    for (table, value) in [
        (
            "radio",
            serde_json::to_value(RadioParams::default()).unwrap(),
        ),
        (
            "planner",
            serde_json::to_value(PlannerSettings::default()).unwrap(),
        ),
        ("sim", serde_json::to_value(SimSettings::default()).unwrap()),
        ("sim.faults", one_fault()),
    ] {
        keys(table, &value, &mut all);
    }
    let known: BTreeSet<(String, String)> = all.into_iter().collect();
    let mut unknown = Vec::new();
    for (table, body) in &sections {
        if !["radio", "planner", "sim"].contains(&table.split('.').next().unwrap()) {
            continue;
        }
        for key in documented_keys(body) {
            if !known.contains(&(table.clone(), key.clone())) {
                unknown.push(format!("[{table}] {key}"));
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "worlds/README.md documents {} key(s) the settings do not have: {}",
        unknown.len(),
        unknown.join(", ")
    );
}

fn relaynet(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .args(args)
        .output()
        .expect("run relaynet");
    assert!(out.status.success(), "relaynet {args:?} failed");
    String::from_utf8(out.stdout).unwrap()
}

/// The long flags `--help` lists (`--help` and `--version` aside).
fn help_flags(help: &str) -> BTreeSet<String> {
    help.lines()
        .filter_map(|line| {
            let line = line.trim_start();
            let line = match line.strip_prefix('-') {
                Some(rest) if !rest.starts_with('-') => {
                    rest.split_once(", ").map_or("", |(_, long)| long)
                }
                _ => line,
            };
            let flag = line.strip_prefix("--")?;
            let name: String = flag
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            Some(format!("--{name}"))
        })
        .filter(|f| f != "--help" && f != "--version")
        .collect()
}

/// The subcommands `relaynet --help` lists.
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_owned)
        .collect()
}

#[test]
fn readme_command_table_lists_every_flag_of_help() {
    let readme = read("README.md");
    let commands = subcommands(&relaynet(&["--help"]));
    assert!(commands.len() >= 7, "{commands:?}");
    let mut missing = Vec::new();
    for command in &commands {
        // The table's rows for this command: `| `relaynet COMMAND ...` | ... |`.
        let head = format!("| `relaynet {command}");
        let rows: Vec<&str> = readme
            .lines()
            .filter(|l| {
                l.strip_prefix(head.as_str())
                    .is_some_and(|rest| rest.starts_with([' ', '`']))
            })
            .collect();
        if rows.is_empty() {
            missing.push(format!("{command}: no row"));
            continue;
        }
        let text = rows.join("\n");
        for flag in help_flags(&relaynet(&[command, "--help"])) {
            let listed = text.match_indices(flag.as_str()).any(|(i, _)| {
                !text[i + flag.len()..].starts_with(|c: char| c.is_ascii_alphanumeric() || c == '-')
            });
            if !listed {
                missing.push(format!("{command} {flag}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "README.md's command table lacks {} flag(s) that --help shows: {}",
        missing.len(),
        missing.join(", ")
    );
}
