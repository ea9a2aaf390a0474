#!/usr/bin/env python3
"""Fails each relay's radio at several times of a mission, over seeds, and prints what the
team made of it (README, "Robot failures").

usage: scripts/fault_table.py [--world WORLD] [--spare X,Y] [--relays 1,2,3,4]
                              [--at 20,50,80] [--kind radio_off] [--seeds 1..5]
                              [--bin PATH] [--out DIR]

Each run is `relaynet run WORLD --seed S --fault R@T:KIND --no-viz --report ...`. With
`--spare X,Y`, the world gets one more robot, a spare relay starting at (X, Y) (the
world's `robots = [...]` must be on one line). The table says how many runs finished the
mission, how many dropped a waypoint with a reason, the median and largest time from the
fault to a new plan (simulated time to detection plus planning), the collisions, and in
how many finished runs every budget held. One CSV row per run goes to DIR/runs.csv.
Defaults: the repository's worlds/levine.toml, every relay, the release binary
($CARGO_TARGET_DIR or the repository's target/, else `relaynet` on PATH) and the
repository's runs/faults/.
"""
import argparse
import csv
import json
import os
import re
import shutil
import statistics
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def numbers(spec, kind=float):
    """`A..B` (inclusive integers) or `A,B,C`."""
    try:
        if ".." in spec:
            a, b = spec.split("..")
            return list(range(int(a), int(b) + 1))
        return [kind(s) for s in spec.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{spec!r}: give A..B or A,B,C")


def binary(given):
    if given:
        return given
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    built = os.path.join(target, "release", "relaynet")
    if os.access(built, os.X_OK):
        return built
    found = shutil.which("relaynet")
    if not found:
        sys.exit("fault_table.py: no relaynet binary: run `cargo build --release`, or pass --bin")
    return found


def with_spare(text, spare, path):
    """The world text with one more robot at `spare`, appended to `robots = [...]`."""
    lines = [k for k, l in enumerate(text.splitlines()) if re.match(r"\s*robots\s*=\s*\[.*\]\s*(#.*)?$", l)]
    if len(lines) != 1:
        sys.exit(f"fault_table.py: --spare needs the `robots = [...]` of {path} on one line")
    out = text.splitlines()
    line = out[lines[0]]
    head, _, comment = line.partition("#")
    head = head.rstrip()
    assert head.endswith("]")
    out[lines[0]] = f"{head[:-1]}, [{spare[0]}, {spare[1]}]]" + (f"  #{comment}" if comment else "")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default=os.path.join(REPO, "worlds", "levine.toml"))
    ap.add_argument("--spare", type=lambda s: numbers(s, float))
    ap.add_argument("--relays", type=lambda s: numbers(s, int))
    ap.add_argument("--at", type=lambda s: numbers(s, float), default=[20.0, 50.0, 80.0])
    ap.add_argument("--kind", default="radio_off", choices=["radio_off", "stop", "slow"])
    ap.add_argument("--seeds", type=lambda s: numbers(s, int), default=list(range(1, 6)))
    ap.add_argument("--bin")
    ap.add_argument("--out", default=os.path.join(REPO, "runs", "faults"))
    args = ap.parse_args()
    exe = binary(args.bin)
    os.makedirs(args.out, exist_ok=True)
    with open(args.world) as f:
        text = f.read()
    world = args.world
    if args.spare:
        text = with_spare(text, args.spare, args.world)
        # Beside the world, so that a relative map path still resolves.
        world = os.path.join(os.path.dirname(os.path.abspath(args.world)), f".faults-{os.getpid()}.toml")
        with open(world, "w") as f:
            f.write(text)
    rows = []
    try:
        check = json.loads(subprocess.run([exe, "check", world, "--json"], capture_output=True, text=True, check=True).stdout)
        n = len(check["team"]["robots"])
        leader = check["team"]["leader"]
        relays = args.relays or [i for i in range(1, n + 1) if i != leader]
        for robot in relays:
            for t in args.at:
                for seed in args.seeds:
                    report = os.path.join(args.out, f"r{robot}-t{t:g}-seed{seed}.json")
                    cmd = [exe, "run", world, "--seed", str(seed), "--no-viz", "-q", "--report", report,
                           "--fault", f"{robot}@{t:g}:{args.kind}"]
                    code = subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode
                    if code not in (0, 1):
                        sys.exit(f"fault_table.py: {' '.join(cmd)} exited {code}")
                    with open(report) as f:
                        r = json.load(f)
                    fault = r["faults"][0] if r["faults"] else {}
                    rows.append({
                        "robot": robot, "at_secs": t, "seed": seed, "exit_code": code,
                        "finished": r["waypoints_reached"] == r["waypoints_total"],
                        "outcome": fault.get("outcome"), "detail": fault.get("detail") or "",
                        "detected_secs": fault.get("detected_secs"),
                        "replan_latency_secs": fault.get("replan_latency_secs"),
                        "collisions": r["collisions"], "budgets_hold": r["budgets_hold"],
                    })
    finally:
        if world != args.world:
            os.remove(world)
    with open(os.path.join(args.out, "runs.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    finished = [r for r in rows if r["finished"]]
    dropped = [r for r in rows if not r["finished"]]
    latency = [r["replan_latency_secs"] for r in rows if r["replan_latency_secs"] is not None]
    print("| runs | finished the mission | dropped a waypoint, with a reason | fault to new plan, median (max) | collisions | budgets held, of the finished |")
    print("|---|---|---|---|---|---|")
    lat = f"{statistics.median(latency):.2f} s ({max(latency):.2f} s)" if latency else "–"
    print(f"| {len(rows)} | {len(finished)} | {sum(1 for r in dropped if r['detail'])} of {len(dropped)} | {lat} "
          f"| {sum(r['collisions'] for r in rows)} | {sum(1 for r in finished if r['budgets_hold'])}/{len(finished)} |")
    for r in dropped:
        print(f"  robot {r['robot']} at {r['at_secs']:g} s, seed {r['seed']}: {r['outcome']}: {r['detail']}", file=sys.stderr)


if __name__ == "__main__":
    main()
