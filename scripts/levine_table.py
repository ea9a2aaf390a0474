#!/usr/bin/env python3
"""Runs the Levine mission over several seeds and prints the Sec. IV table beside the
paper's figures (README, "The Levine mission").

usage: scripts/levine_table.py [--seeds 1..10] [--preset NAME] [--world WORLD] [--bin PATH]
                               [--out DIR]

Each seed runs `relaynet run WORLD --seed S --no-viz --report DIR/S.json` (with
`--preset NAME` when given: `paper` or `relaynet`); the table
averages each node's fraction of samples below its threshold over the seeds. It works from
any directory: the defaults are the repository's worlds/levine.toml, the release binary
($CARGO_TARGET_DIR or the repository's target/, else `relaynet` on PATH) and the
repository's runs/levine-table/; paths given on the command line are relative to the
current directory.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PAPER = {1: 9.2, 2: 0.8, 3: 0.3, 4: 0.6, 5: 2.9}  # Sec. IV-A, percent of time below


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


def default_binary():
    """The release binary of this checkout, else `relaynet` on PATH."""
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    built = os.path.join(target, "release", "relaynet")
    if os.path.exists(built):
        return built
    return shutil.which("relaynet") or built


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1..10", help="A..B or A,B,C (default 1..10)")
    ap.add_argument("--world", default=os.path.join(REPO, "worlds", "levine.toml"))
    ap.add_argument("--bin", default=default_binary(), help="the relaynet binary")
    ap.add_argument("--preset", help="planner preset (paper or relaynet; default: the world's)")
    ap.add_argument("--out", help="where the per-seed reports go "
                    "(default runs/levine-table, or runs/levine-table-PRESET)")
    args = ap.parse_args()
    try:
        seed_list = seeds(args.seeds)
    except argparse.ArgumentTypeError as e:
        ap.error(f"--seeds {e}")
    if not (os.path.exists(args.bin) or shutil.which(args.bin)):
        sys.exit(f"levine_table: no relaynet binary at {args.bin}: run `cargo build --release` "
                 "in the repository, or pass --bin PATH")
    if not os.path.isfile(args.world):
        sys.exit(f"levine_table: no world file at {args.world}")
    if args.out is None:
        name = "levine-table" + (f"-{args.preset}" if args.preset else "")
        args.out = os.path.join(REPO, "runs", name)
    os.makedirs(args.out, exist_ok=True)
    reports = []
    for s in seed_list:
        path = os.path.join(args.out, f"{s}.json")
        if os.path.exists(path):
            os.remove(path)
        cmd = [args.bin, "run", args.world, "--seed", str(s), "--no-viz", "-q", "--report", path]
        if args.preset:
            cmd += ["--preset", args.preset]
        rc = subprocess.run(cmd).returncode
        if rc == 2:
            sys.exit(f"levine_table: `{' '.join(cmd)}` failed with bad input (exit 2)")
        if not os.path.exists(path):
            sys.exit(f"levine_table: `{' '.join(cmd)}` exited {rc} and wrote no report")
        with open(path) as f:
            reports.append(json.load(f))
    n = len(reports)
    nodes = [node["id"] for node in reports[0]["nodes"]]
    roles = {node["id"]: node["role"] for node in reports[0]["nodes"]}
    shown = os.path.relpath(os.path.abspath(args.world), REPO)
    if shown.startswith(".."):
        shown = args.world
    preset = reports[0].get("preset", "?")
    keys = reports[0].get("planner_overrides") or []
    over = f", keys set over it: {', '.join(keys)}" if keys else ""
    print(f"{shown}: {n} seeds ({args.seeds}), ε = {reports[0]['confidence']}, preset {preset}{over}")
    print(f"{'node':>4}  {'role':<6}  {'ours: % below (mean, min–max)':<32}  {'predicted P':>11}  {'paper':>6}")
    for i in nodes:
        fr = [100 * next(x for x in r["nodes"] if x["id"] == i)["fraction_below"] for r in reports]
        pp = [next(x for x in r["nodes"] if x["id"] == i)["predicted_probability"] for r in reports]
        paper = f"{PAPER[i]:.1f}%" if i in PAPER else "-"
        print(f"{i:>4}  {roles[i]:<6}  {sum(fr)/n:5.1f}%  ({min(fr):4.1f}–{max(fr):4.1f}%){'':<14}  {sum(pp)/n:11.3f}  {paper:>6}")
    summ = [100 * r["sum_fraction_below"] for r in reports]
    union = [100 * r["union_fraction_below"] for r in reports]
    print(f"{'sum':>4}  {'':<6}  {sum(summ)/n:5.1f}%  ({min(summ):4.1f}–{max(summ):4.1f}%){'':<14}  {'':>11}  {'13.8%':>6}")
    print(f"{'any':>4}  {'union':<6}  {sum(union)/n:5.1f}%  ({min(union):4.1f}–{max(union):4.1f}%)")
    reached = sum(r["waypoints_reached"] == r["waypoints_total"] for r in reports)
    coll = sum(r["collisions"] for r in reports)
    holds = sum(1 for r in reports if r["budgets_hold"])
    durs = [r["mission_duration_secs"] for r in reports]
    plans = [r["planning_time_secs"] for r in reports]
    rtfs = [r["realtime_factor"] for r in reports if r["realtime_factor"]]
    print(f"all waypoints reached in {reached}/{n} runs; budgets held in {holds}/{n}; {coll} collisions")
    print(f"mission {sum(durs)/n:.1f} s simulated (mean; {min(durs):.1f}–{max(durs):.1f}), "
          f"planning {sum(plans)/n:.2f} s wall (mean; {min(plans):.2f}–{max(plans):.2f}), "
          f"simulation {sum(rtfs)/max(len(rtfs), 1):.0f}x real time")
    for s, r in zip(seed_list, reports):
        if r["waypoints_reached"] == r["waypoints_total"]:
            continue
        failed = [w for w in r["waypoints"] if not w["reached"]]
        where = ", ".join(
            f"waypoint {w['waypoint']}: {w['outcome'].get('kind', '?')}"
            + (f" ({w['outcome']['reason']})" if w["outcome"].get("reason") else "")
            for w in failed) or "no waypoint attempted"
        print(f"seed {s}: {r['waypoints_reached']}/{r['waypoints_total']} waypoints; {where}")


if __name__ == "__main__":
    main()
