#!/usr/bin/env python3
"""Runs a mission under truth channels that depart from the planner's model, open loop,
with re-planning on a shortfall and with the channel learner, over several seeds, and
prints how often every budget held (README, "When the world is not the model").

usage: scripts/mismatch_table.py [--world WORLD] [--seeds 1..10] [--bin PATH]
                                 [--out DIR] [--subtask-timeout SECS] [--robots N]
                                 [--leader-rate A]

For each truth (the model itself; every wall attenuating, `obstacle_shadowing =
"per_obstacle"`; σ_S = 8 dB of shadowing with fading correlation 0.9; the path-loss
exponent 0.3 above and below the model's) and each strategy
(open loop; `[sim.replan] enabled`; `[sim.learning] enabled`; both), the script writes
the world with those `[sim]` tables appended to DIR (the world must not set `[sim.truth]`,
`[sim.replan]` or `[sim.learning]` itself), runs `relaynet run` for every seed and reads
the reports (`--robots`, `--leader-rate` and `--subtask-timeout` go to `relaynet run`).
A run "holds" when every waypoint is reached, every node is within its
budget and no robot collided (exit code 0). The table goes to standard output; one CSV
row per run goes to DIR/runs.csv. Paths on the command line are relative to the current
directory; the defaults are the repository's worlds/levine.toml, the release binary
($CARGO_TARGET_DIR or the repository's target/, else `relaynet` on PATH) and the
repository's runs/mismatch/.
"""
import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TRUTHS = [
    ("the model itself", ""),
    ("every wall attenuates", '[sim.truth]\nobstacle_shadowing = "per_obstacle"\n'),
    (
        "σ_S = 8 dB, fading correlation 0.9",
        "[sim.truth]\nshadowing_std_db = 8.0\nfading_correlation = 0.9\n",
    ),
    ("path-loss exponent +0.3", "[sim.truth]\npath_loss_exponent_offset = 0.3\n"),
    ("path-loss exponent −0.3", "[sim.truth]\npath_loss_exponent_offset = -0.3\n"),
]
STRATEGIES = [
    ("open loop", ""),
    ("re-plan", "[sim.replan]\nenabled = true\n"),
    ("learn", "[sim.learning]\nenabled = true\n"),
    ("learn + re-plan", "[sim.replan]\nenabled = true\n[sim.learning]\nenabled = true\n"),
]


def seeds(spec):
    """`A..B` (inclusive) or `A,B,C`."""
    try:
        if ".." in spec:
            a, b = spec.split("..")
            out = list(range(int(a), int(b) + 1))
        else:
            out = [int(s) for s in spec.split(",")]
    except ValueError:
        out = []
    if not out:
        raise argparse.ArgumentTypeError(f"{spec!r}: give seeds as A..B or A,B,C")
    return out


def binary(given):
    if given:
        return given
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    built = os.path.join(target, "release", "relaynet")
    if os.access(built, os.X_OK):
        return built
    found = shutil.which("relaynet")
    if not found:
        sys.exit("mismatch_table.py: no relaynet binary: run `cargo build --release`, or pass --bin")
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default=os.path.join(REPO, "worlds", "levine.toml"))
    ap.add_argument("--seeds", type=seeds, default=seeds("1..10"))
    ap.add_argument("--bin")
    ap.add_argument("--out", default=os.path.join(REPO, "runs", "mismatch"))
    ap.add_argument("--subtask-timeout", type=float)
    ap.add_argument("--robots", type=int, help="the team of the first N robot starts")
    ap.add_argument("--leader-rate", type=float, help="the leader's a_min")
    args = ap.parse_args()
    exe = binary(args.bin)
    with open(args.world) as f:
        base = f.read()
    if "[sim.truth]" in base or "[sim.replan]" in base or "[sim.learning]" in base:
        sys.exit(f"mismatch_table.py: {args.world} sets [sim.*] tables; give a world without them")
    os.makedirs(args.out, exist_ok=True)
    world_dir = os.path.dirname(os.path.abspath(args.world))
    rows = []
    print(f"{os.path.basename(args.world)}, seeds {args.seeds[0]}..{args.seeds[-1]}: "
          "runs with every budget held, worst node's % of time below (min-max), "
          "median planning s", file=sys.stderr)
    header = "| truth channel (planner keeps the model) | " + " | ".join(s for s, _ in STRATEGIES) + " |"
    lines = [header, "|---" * (len(STRATEGIES) + 1) + "|"]
    for t, (truth, truth_toml) in enumerate(TRUTHS):
        cells = []
        for k, (strategy, strategy_toml) in enumerate(STRATEGIES):
            # Written beside the world, so that a relative map path still resolves.
            world = os.path.join(world_dir, f".mismatch-{os.getpid()}-{t}{k}.toml")
            with open(world, "w") as f:
                f.write(base + "\n" + truth_toml + strategy_toml)
            held, worst, planning = 0, [], []
            try:
                for seed in args.seeds:
                    report = os.path.join(args.out, f"t{t}-s{k}-seed{seed}.json")
                    cmd = [exe, "run", world, "--seed", str(seed), "--no-viz", "-q",
                           "--report", report]
                    if args.subtask_timeout:
                        cmd += ["--subtask-timeout", str(args.subtask_timeout)]
                    if args.robots:
                        cmd += ["--robots", str(args.robots)]
                    if args.leader_rate is not None:
                        cmd += ["--leader-rate", str(args.leader_rate)]
                    code = subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode
                    if code not in (0, 1):
                        sys.exit(f"mismatch_table.py: {' '.join(cmd)} exited {code}")
                    with open(report) as f:
                        r = json.load(f)
                    below = max(n["fraction_below"] for n in r["nodes"]) * 100
                    updates = len((r.get("learning") or {}).get("updates", []))
                    held += code == 0
                    worst.append(below)
                    planning.append(r["planning_time_secs"])
                    rows.append({
                        "truth": truth, "strategy": strategy, "seed": seed,
                        "holds": code == 0, "waypoints_reached": r["waypoints_reached"],
                        "waypoints_total": r["waypoints_total"],
                        "worst_percent_below": round(below, 2),
                        "replans": r["replans"], "model_updates": updates,
                        "planning_time_secs": r["planning_time_secs"],
                    })
            finally:
                os.remove(world)
            cells.append(f"{held}/{len(args.seeds)}, {min(worst):.0f}–{max(worst):.0f}%, "
                         f"{statistics.median(planning):.2f} s")
            print(f"  {truth} / {strategy}: {cells[-1]}", file=sys.stderr, flush=True)
        lines.append(f"| {truth} | " + " | ".join(cells) + " |")
    with open(os.path.join(args.out, "runs.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
