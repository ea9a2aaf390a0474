#!/usr/bin/env python3
"""Prints, per team size N of a `relaynet bench` results CSV, how many trials solved the
mission, the planning time per subtask, and where the planner's time went.

usage: scripts/scale_table.py RESULTS.csv [--markdown]

Columns: trials solved / run; subtasks solved / attempted; median and max planning time
per solved subtask, seconds; median mission planning time of the solved trials; the
median solve of eq. (5), ms; and the share of planning time in the SOCP of eq. (5), the
rate fills, NEAREST, sampling, collision checks, Alg. 3's prediction and smoothing (the
planner's own timers, summed over all trials of that N; smoothing overlaps the others,
since it solves eq. (5) and fills rates too).

Example (the README's scaling table):

    relaynet bench worlds/campus.toml --robots 12,16,24,32 --rates 0.2 \\
        --confidence 0.75 --trials 10 --timeout-secs 300 -o runs/campus.csv
    scripts/scale_table.py runs/campus.csv --markdown
"""
import argparse
import csv
import statistics
import sys

PARTS = [
    ("socp", "socp_secs"),
    ("rates", "rates_secs"),
    ("nn", "nn_secs"),
    ("sampling", "sampling_secs"),
    ("geometry", "geometry_secs"),
    ("prediction", "prediction_secs"),
    ("smoothing", "smoothing_secs"),
]


def rows_by_n(path):
    by_n = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            by_n.setdefault(int(row["n_robots"]), []).append(row)
    return by_n


def line(n, rows):
    solved = [r for r in rows if r["solved"] == "true"]
    subtasks = sum(int(r["subtasks"]) for r in rows)
    subtasks_solved = sum(int(r["subtasks_solved"]) for r in rows)
    # A trial's last attempted subtask is the one that failed when it did not solve.
    per_subtask = []
    for r in rows:
        secs = [float(s) for s in r["subtask_secs"].split(";") if s]
        k = int(r["subtasks_solved"])
        per_subtask.extend(secs[:k])
    planning = sum(float(r["planning_time_secs"]) for r in rows)
    solves = sum(int(r["socp_solves"]) for r in rows)
    socp = sum(float(r["socp_secs"]) for r in rows)
    shares = [
        100.0 * sum(float(r[col]) for r in rows) / planning if planning > 0 else 0.0
        for _, col in PARTS
    ]
    return [
        str(n),
        f"{len(solved)}/{len(rows)}",
        f"{subtasks_solved}/{subtasks}",
        f"{statistics.median(per_subtask):.2f}" if per_subtask else "-",
        f"{max(per_subtask):.1f}" if per_subtask else "-",
        f"{statistics.median(float(r['planning_time_secs']) for r in solved):.1f}"
        if solved
        else "-",
        f"{1000.0 * socp / solves:.2f}" if solves else "-",
    ] + [f"{s:.0f}%" for s in shares]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="a relaynet bench results CSV")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = ap.parse_args()
    try:
        by_n = rows_by_n(args.results)
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"scale_table.py: {args.results}: {e}")
    head = [
        "N",
        "missions solved",
        "subtasks solved",
        "median s/subtask",
        "max s/subtask",
        "median s/mission",
        "ms/solve",
    ] + [name for name, _ in PARTS]
    table = [line(n, by_n[n]) for n in sorted(by_n)]
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for row in table:
            print("| " + " | ".join(row) + " |")
    else:
        widths = [max(len(h), *(len(r[i]) for r in table)) for i, h in enumerate(head)]
        for row in [head] + table:
            print("  ".join(c.rjust(w) for c, w in zip(row, widths)))


if __name__ == "__main__":
    main()
