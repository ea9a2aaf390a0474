#!/usr/bin/env python3
"""Runs the Levine mission over several seeds and prints the Sec. IV table beside the
paper's figures (README, "The Levine mission").

usage: scripts/levine_table.py [--seeds 1..10] [--world worlds/levine.toml] [--bin PATH]

Each seed runs `relaynet run WORLD --seed S --no-viz --report runs/levine-table/S.json`;
the table averages each node's fraction of samples below its threshold over the seeds.
"""
import argparse
import json
import os
import subprocess
import sys

PAPER = {1: 9.2, 2: 0.8, 3: 0.3, 4: 0.6, 5: 2.9}  # Sec. IV-A, percent of time below


def seeds(spec):
    if ".." in spec:
        a, b = spec.split("..")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in spec.split(",")]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1..10")
    ap.add_argument("--world", default="worlds/levine.toml")
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--bin", default=os.path.join(target, "release", "relaynet"))
    ap.add_argument("--out", default="runs/levine-table")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    reports = []
    for s in seeds(args.seeds):
        path = os.path.join(args.out, f"{s}.json")
        cmd = [args.bin, "run", args.world, "--seed", str(s), "--no-viz", "-q", "--report", path]
        rc = subprocess.run(cmd).returncode
        if rc == 2:
            sys.exit(f"{' '.join(cmd)} failed with bad input")
        with open(path) as f:
            reports.append(json.load(f))
    n = len(reports)
    nodes = [node["id"] for node in reports[0]["nodes"]]
    roles = {node["id"]: node["role"] for node in reports[0]["nodes"]}
    print(f"{args.world}: {n} seeds ({args.seeds}), ε = {reports[0]['confidence']}")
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
    holds = sum(r["budgets_hold"] for r in reports)
    dur = sum(r["mission_duration_secs"] for r in reports) / n
    plan = sum(r["planning_time_secs"] for r in reports) / n
    rtf = sum(r["realtime_factor"] for r in reports) / n
    print(f"all waypoints reached in {reached}/{n} runs; budgets held in {holds}/{n}; {coll} collisions")
    print(f"mean mission {dur:.1f} s simulated, planning {plan:.2f} s wall, simulation {rtf:.0f}x real time")


if __name__ == "__main__":
    main()
