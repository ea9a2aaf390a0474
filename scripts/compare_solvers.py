#!/usr/bin/env python3
"""Compare three ways of solving the robust-routing SOCP of eq. (5) on the same instances.

1. cvxpy, modelling the problem afresh for every instance (as public research code does),
   solved with Clarabel;
2. the Clarabel Python package called directly on a hand-built conic form (the same
   structure relaynet builds: α ≥ 0 rows, time budgets, one second-order cone per robot);
3. `relaynet route` (times from its `solve_time_secs`; `--cold` builds a fresh workspace
   per instance so that setup is always included, the default reuses one per N).

It prints the median milliseconds per solve for each, side by side, for N = 3, 5, 8, 10 by
default, and checks that the a_Δ agree. It writes the instance files (JSON lines) into a
temporary directory, or reads `--files`.

A second table compares `relaynet route --method colgen` (column generation over links,
`src/routing/columns.rs`) with the dense solves: its median milliseconds per solve (with the
default tolerances 1e-8, and with `--tol 1e-6`), the ratio of Clarabel-from-Python's dense
solve time to it, the rounds of the loop and the links of the working set at the optimum
(median and largest), and the largest |Δa_Δ| against relaynet's dense solve at 1e-8, which
must stay within `--colgen-tol` (1e-6) for the default tolerances. A third table gives the
planner's solve: `--tol 1e-6 --dense-max-links 56 --lowrank-max-links 1000000` (the
planner's defaults, read from `relaynet check --json`), relaynet's
interior-point method (`src/routing/ipm.rs`, a dense Newton solve up to 56 links and the
low-rank one above), dense and by column generation, against Clarabel at the same
tolerances and Clarabel-from-Python, with its fallbacks to Clarabel and the a_Δ it gives
up against the solve at 1e-8.

Python packages: on its first run the script creates a venv with numpy, scipy, cvxpy and
clarabel from PyPI, about 0.5 GB, at `.venv-solvers/` in the repository root (git-ignored),
or at `--venv DIR`, and says so before it installs anything. Delete the folder to remove
it.

Instances (`--layout walk`, the default): N robots on a random walk (0.5 m steps) in a 30 m
square with the sink at a corner; eq. (4) path loss (L0 = -51 dBm, n = 2.1, 7.6 dB per
wall, 0 to 4 walls per pair, none for 40% of pairs), fading variance 32 dB² over a -70 dBm
noise floor, R = erf(sqrt(SNR)), and the rate moments R̄, R̃ from 64 fading samples per
pair (reciprocal channel, so symmetric), links with R̄ < 0.01 pruned. `--layout chain`
(sizes 8, 16, 24, 32 by default): dense chains, N robots along a 4 m wide street from the
sink (spacing 3 to 6 m), on a random walk of 0.3 m steps, every pair in line of sight and
every link kept (r_min = 0), as `cargo bench --bench routing -- routing_chain` solves. Half
of the robots have a requirement a_i,min in (0, 0.3), ε = 0.8. The walk makes consecutive
instances similar, as the planner's EXTEND steps are.

Usage: python3 scripts/compare_solvers.py [--layout walk|chain] [--sizes 3 5 8 10]
                                         [--count 60] [--relaynet PATH] [--venv DIR]
"""

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(REPO, ".venv-solvers")
PACKAGES = ["numpy", "scipy", "cvxpy", "clarabel"]


def planner_ipm(relaynet):
    """The `relaynet route` flags of the planner's solve: its tolerances and the defaults of
    `[planner.routing_settings] dense_max_links` and `lowrank_max_links`, read from
    `relaynet check --json` so that they follow the code."""
    out = subprocess.run(
        [relaynet, "check", os.path.join(REPO, "worlds", "benchmark.toml"), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    routing = json.loads(out)["planner"]["routing_settings"]
    return [
        "--tol", "1e-6",
        "--dense-max-links", str(routing["dense_max_links"]),
        "--lowrank-max-links", str(routing["lowrank_max_links"]),
    ]



def ensure_venv(venv):
    """Re-executes this script inside the solvers venv, creating it on first use."""
    if os.path.realpath(sys.prefix) == os.path.realpath(venv):
        return
    py = os.path.join(venv, "bin", "python")
    if not os.path.exists(py):
        print(
            f"compare_solvers: creating a Python venv at {venv} and installing "
            f"{', '.join(PACKAGES)} from PyPI into it (about 0.5 GB, once; delete the "
            f"folder to remove it, or pass --venv DIR to put it elsewhere)",
            file=sys.stderr,
            flush=True,
        )
        try:
            subprocess.check_call([sys.executable, "-m", "venv", venv])
            subprocess.check_call([py, "-m", "pip", "install", "-q", *PACKAGES])
        except (OSError, subprocess.CalledProcessError) as e:
            sys.exit(f"compare_solvers: could not set up {venv}: {e}")
        print(f"compare_solvers: {venv} is ready", file=sys.stderr, flush=True)
    os.execv(py, [py, os.path.abspath(__file__), *sys.argv[1:]])


def norm_ppf(p):
    from scipy.stats import norm

    return float(norm.ppf(p))


# --------------------------------------------------------------------------- instances


def rate_moments(np, rng, pos, walls):
    """R̄, R̃ of every pair from 64 fading samples of eq. (4), one draw per unordered pair."""
    n1 = len(pos)
    d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
    d = np.maximum(d, 0.5)
    mean_dbm = -51.0 - 21.0 * np.log10(d) - 7.6 * walls
    z = np.triu(rng.standard_normal((64, n1, n1)), 1)
    z = z + np.transpose(z, (0, 2, 1))
    snr = 10.0 ** ((mean_dbm[None] - math.sqrt(32.0) * z + 70.0) / 10.0)
    from scipy.special import erf

    r = erf(np.sqrt(snr))
    rbar = r.mean(0)
    rvar = np.maximum((r * r).mean(0) - rbar * rbar, 0.0)
    np.fill_diagonal(rbar, 0.0)
    np.fill_diagonal(rvar, 0.0)
    return rbar, rvar


def make_instances(np, n, count, seed, r_min, layout="walk"):
    rng = np.random.default_rng(seed)
    if layout == "chain":
        x = np.cumsum(rng.uniform(3.0, 6.0, n))
        pos = np.vstack([[0.0, 0.0], np.column_stack([x, rng.uniform(-2.0, 2.0, n)])])
        walls = np.zeros((n + 1, n + 1))
    else:
        pos = np.vstack([[0.0, 0.0], rng.uniform(0.0, 30.0, (n, 2))])
        walls = np.where(rng.uniform(size=(n + 1, n + 1)) < 0.4, 0, rng.integers(1, 5, (n + 1, n + 1)))
        walls = np.triu(walls, 1)
        walls = (walls + walls.T).astype(float)
    a_min = np.where(rng.uniform(size=n + 1) < 0.5, rng.uniform(0.0, 0.3, n + 1), 0.0)
    a_min[0] = 0.0
    out = []
    for _ in range(count):
        if layout == "chain":
            step = rng.normal(0.0, 0.3, (n + 1, 2))
            step[0] = 0.0
            pos = pos + step
            pos[:, 1] = np.clip(pos[:, 1], -2.0, 2.0)
        else:
            step = rng.normal(0.0, 0.5, (n + 1, 2))
            step[0] = 0.0
            pos = np.clip(pos + step, 0.0, 30.0)
        rbar, rvar = rate_moments(np, rng, pos, walls)
        out.append(
            {"rbar": rbar.tolist(), "rvar": rvar.tolist(), "a_min": a_min.tolist(), "eps": 0.8, "r_min": r_min}
        )
    return out


# --------------------------------------------------------------------------- solvers


def kept_links(inst, r_min):
    rbar = inst["rbar"]
    n1 = len(rbar)
    return [(i, j) for i in range(1, n1) for j in range(n1) if j != i and rbar[i][j] >= r_min]


def solve_cvxpy(inst, r_min):
    """Models and solves eq. (5) with cvxpy + Clarabel; returns (a_delta, seconds).

    Vectorised the way a careful cvxpy user writes it (one incidence matrix for the mean
    rates, one cone per robot over the links touching it), so the comparison is with good
    cvxpy code, not a scalar-loop model.
    """
    import cvxpy as cp
    import numpy as np
    from scipy import sparse

    t0 = time.perf_counter()
    rbar, rvar = np.array(inst["rbar"]), np.array(inst["rvar"])
    n1 = len(rbar)
    kappa = norm_ppf(inst["eps"])
    links = kept_links(inst, r_min)
    src = np.array([i for i, _ in links])
    dst = np.array([j for _, j in links])
    r = rbar[src, dst]
    sd = np.sqrt(rvar[src, dst])
    nl = len(links)
    cols = np.arange(nl)
    # mean[i-1] = sum_out alpha R - sum_in alpha R;  budget[i-1] = sum_out alpha
    into = dst >= 1
    mean_m = sparse.csr_matrix(
        (np.concatenate([r, -r[into]]), (np.concatenate([src, dst[into]]) - 1, np.concatenate([cols, cols[into]]))),
        shape=(n1 - 1, nl),
    )
    budget_m = sparse.csr_matrix((np.ones(nl), (src - 1, cols)), shape=(n1 - 1, nl))
    alpha = cp.Variable(nl, nonneg=True)
    a_delta = cp.Variable()
    a_min = np.array(inst["a_min"][1:])
    margin = mean_m @ alpha - a_min - a_delta
    cons = [budget_m @ alpha <= 1]
    scaled = cp.multiply(kappa * sd, alpha)
    for i in range(1, n1):
        touch = np.nonzero((src == i) | (dst == i))[0]
        if len(touch) == 0:
            cons.append(margin[i - 1] >= 0)
        else:
            cons.append(cp.SOC(margin[i - 1], scaled[touch]))
    prob = cp.Problem(cp.Maximize(a_delta), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(a_delta.value), time.perf_counter() - t0


def build_conic(inst, r_min):
    """The conic form relaynet builds (src/routing/pattern.rs), as scipy CSC."""
    import clarabel
    import numpy as np
    from scipy import sparse

    rbar, rvar = inst["rbar"], inst["rvar"]
    n1 = len(rbar)
    n = n1 - 1
    kappa = norm_ppf(inst["eps"])
    links = kept_links(inst, r_min)
    nl = len(links)
    deg = [0] * n1
    for i, j in links:
        deg[i] += 1
        if j >= 1:
            deg[j] += 1
    rows, cols, vals = [], [], []
    b = []
    for e in range(nl):  # alpha >= 0
        rows.append(e), cols.append(e), vals.append(-1.0), b.append(0.0)
    for i in range(1, n1):  # budgets
        for e, (a, _) in enumerate(links):
            if a == i:
                rows.append(nl + i - 1), cols.append(e), vals.append(1.0)
        b.append(1.0)
    r = nl + n
    for i in range(1, n1):  # isolated robots
        if deg[i] == 0:
            rows.append(r), cols.append(nl), vals.append(1.0), b.append(-inst["a_min"][i])
            r += 1
    nonneg = r
    cones = [clarabel.NonnegativeConeT(nonneg)]
    for i in range(1, n1):
        if deg[i] == 0:
            continue
        r0 = r
        rows.append(r0), cols.append(nl), vals.append(1.0)
        b.append(-inst["a_min"][i])
        r += 1
        for e, (a, c) in enumerate(links):
            if a == i or c == i:
                rows.append(r0), cols.append(e), vals.append(-rbar[a][c] if a == i else rbar[a][c])
                rows.append(r), cols.append(e), vals.append(-kappa * math.sqrt(rvar[a][c]))
                b.append(0.0)
                r += 1
        cones.append(clarabel.SecondOrderConeT(1 + deg[i]))
    A = sparse.csc_matrix((vals, (rows, cols)), shape=(r, nl + 1))
    P = sparse.csc_matrix((nl + 1, nl + 1))
    q = np.zeros(nl + 1)
    q[-1] = -1.0
    return P, q, A, np.array(b), cones


def solve_clarabel(inst, r_min):
    """Returns (a_delta, build secs, setup secs, Clarabel's own solve_time)."""
    import clarabel

    t0 = time.perf_counter()
    P, q, A, b, cones = build_conic(inst, r_min)
    t1 = time.perf_counter()
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
    t2 = time.perf_counter()
    sol = solver.solve()
    return float(sol.x[-1]), t1 - t0, t2 - t1, float(sol.solve_time), int(sol.iterations)


def run_relaynet(binary, path, cold, extra=()):
    cmd = [binary, "route", path] + (["--cold"] if cold else []) + list(extra)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines()]


# --------------------------------------------------------------------------- main


def ms(xs):
    return 1e3 * statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--layout",
        choices=["walk", "chain"],
        default="walk",
        help="walk: robots in a 30 m square; chain: dense chains along a street, every link kept",
    )
    ap.add_argument("--sizes", type=int, nargs="+", help="robots (default 3 5 8 10; chain: 8 16 24 32)")
    ap.add_argument("--count", type=int, default=60, help="instances per size")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--r-min", type=float, help="pruning threshold, all ways (default 0.01; chain: 0, every link kept)"
    )
    ap.add_argument(
        "--colgen-tol", type=float, default=1e-6, help="allowed |a_delta| of column generation against dense"
    )
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    ap.add_argument("--relaynet", default=os.path.join(target, "release", "relaynet"))
    ap.add_argument("--files", nargs="*", help="instance JSONL files instead of generated ones")
    ap.add_argument("--tol", type=float, default=1e-5, help="allowed |a_delta| disagreement")
    ap.add_argument("--keep", help="also write the generated instance files into this directory")
    ap.add_argument(
        "--venv",
        default=VENV,
        help="the venv with numpy, scipy, cvxpy and clarabel (created on first use, about 0.5 GB)",
    )
    args = ap.parse_args()
    if args.sizes is None:
        args.sizes = [8, 16, 24, 32] if args.layout == "chain" else [3, 5, 8, 10]
    if args.r_min is None:
        args.r_min = 0.0 if args.layout == "chain" else 0.01
    if not os.path.exists(args.relaynet):
        sys.exit(f"no relaynet binary at {args.relaynet}: cargo build --release, or pass --relaynet")
    ensure_venv(os.path.abspath(args.venv))
    import numpy as np

    planner_flags = planner_ipm(args.relaynet)
    dense_max_links = planner_flags[planner_flags.index("--dense-max-links") + 1]

    with tempfile.TemporaryDirectory() as tmp:
        files = args.files or []
        if not files:
            for n in args.sizes:
                path = os.path.join(tmp, f"routing-n{n}.jsonl")
                with open(path, "w") as f:
                    for inst in make_instances(np, n, args.count, args.seed + n, args.r_min, args.layout):
                        f.write(json.dumps(inst) + "\n")
                files.append(path)
                if args.keep:
                    os.makedirs(args.keep, exist_ok=True)
                    shutil.copy(path, args.keep)
        header = (
            f"{'N':>3} {'inst':>5} {'cvxpy':>9} {'clar.py':>9} {'clar.py':>9} {'relaynet':>9} "
            f"{'relaynet':>9} {'relaynet':>9} {'setup':>7} {'vs':>6} {'vs':>6} {'max':>8} {'iterations':>12}"
        )
        sub = (
            f"{'':>3} {'':>5} {'total':>9} {'solve':>9} {'setup':>9} {'cold':>9} "
            f"{'warm':>9} {'plan':>9} {'%cold':>7} {'cvxpy':>6} {'cvxpy':>6} {'|Δa_Δ|':>8} {'py/cold/plan':>12}"
        )
        print("median ms per solve")
        print(header)
        print(sub)
        ok = True
        colgen_rows = []
        dense_rows = []
        for path in files:
            insts = [json.loads(l) for l in open(path) if l.strip()]
            n = len(insts[0]["rbar"]) - 1
            r_mins = [inst.get("r_min", 0.01) for inst in insts]
            cv = [solve_cvxpy(x, rm) for x, rm in zip(insts, r_mins)]
            cl = [solve_clarabel(x, rm) for x, rm in zip(insts, r_mins)]
            cold = run_relaynet(args.relaynet, path, cold=True)
            warm = run_relaynet(args.relaynet, path, cold=False)
            plan = run_relaynet(args.relaynet, path, cold=False, extra=["--tol", "1e-6"])
            cg = run_relaynet(args.relaynet, path, cold=False, extra=["--method", "colgen"])
            cg_plan = run_relaynet(args.relaynet, path, cold=False, extra=["--method", "colgen", "--tol", "1e-6"])
            dense = run_relaynet(args.relaynet, path, cold=False, extra=planner_flags)
            dense_cg = run_relaynet(args.relaynet, path, cold=False, extra=["--method", "colgen"] + planner_flags)
            dense_loss = max(d["a_delta"] - e["a_delta"] for d, e in zip(warm, dense))
            dense_cg_loss = max(d["a_delta"] - e["a_delta"] for d, e in zip(warm, dense_cg))
            ok &= -args.tol <= dense_loss <= 1e-4 and -args.tol <= dense_cg_loss <= 1e-4
            t_py = statistics.median([b[3] for b in cl])
            t_ipm = statistics.median([e["solve_time_secs"] for e in dense])
            t_ipm_cg = statistics.median([e["solve_time_secs"] for e in dense_cg])
            fallbacks = sum(e["ipm_fallbacks"] for e in dense + dense_cg)
            dense_rows.append(
                f"{n:>3} {len(insts):>5} {statistics.median([d['links'] for d in warm]):>6.0f} "
                f"{ms([b[3] for b in cl]):>9.3f} {ms([p['solve_time_secs'] for p in plan]):>9.3f} "
                f"{1e3 * t_ipm:>9.3f} {1e3 * t_ipm_cg:>9.3f} "
                f"{statistics.median([p['solve_time_secs'] for p in plan]) / t_ipm:>6.1f}x "
                f"{t_py / t_ipm:>7.1f}x {t_py / t_ipm_cg:>7.1f}x "
                f"{statistics.median([p['iterations'] for p in plan]):>5.0f}/{statistics.median([e['iterations'] for e in dense]):<5.0f} "
                f"{fallbacks:>5} {dense_loss:>9.1e} {dense_cg_loss:>9.1e}"
            )
            cg_diff = max(abs(c["a_delta"] - d["a_delta"]) for c, d in zip(cg, warm))
            cg_diff_plan = max(abs(c["a_delta"] - d["a_delta"]) for c, d in zip(cg_plan, warm))
            ok &= cg_diff <= args.colgen_tol
            gap = max(c["bound"] - c["a_delta"] if c["bound"] is not None else 0.0 for c in cg)
            colgen_rows.append(
                f"{n:>3} {len(insts):>5} {statistics.median([d['links'] for d in warm]):>6.0f} "
                f"{ms([b[3] for b in cl]):>9.3f} {ms([d['solve_time_secs'] for d in warm]):>9.3f} "
                f"{ms([c['solve_time_secs'] for c in cg]):>9.3f} {ms([c['solve_time_secs'] for c in cg_plan]):>9.3f} "
                f"{statistics.median([b[3] for b in cl]) / statistics.median([c['solve_time_secs'] for c in cg]):>6.1f}x "
                f"{statistics.median([c['rounds'] for c in cg]):>4.0f}/{max(c['rounds'] for c in cg):<3} "
                f"{statistics.median([c['links'] for c in cg]):>5.0f}/{max(c['links'] for c in cg):<5} "
                f"{cg_diff:>8.1e} {cg_diff_plan:>8.1e} {gap:>8.1e}"
            )
            diff = 0.0
            for a, b, c, d in zip(cv, cl, cold, warm):
                diff = max(diff, abs(a[0] - b[0]), abs(a[0] - c["a_delta"]), abs(a[0] - d["a_delta"]))
            # Planning tolerances may only under-report the slack, by little.
            plan_loss = max(a[0] - p["a_delta"] for a, p in zip(cv, plan))
            ok &= -args.tol <= plan_loss <= 1e-4
            ok &= diff <= args.tol
            t_cold = [c["solve_time_secs"] for c in cold]
            setup_cold = [c["setup_time_secs"] / c["solve_time_secs"] for c in cold]
            print(
                f"{n:>3} {len(insts):>5} {ms([a[1] for a in cv]):>9.3f} {ms([b[3] for b in cl]):>9.3f} "
                f"{ms([b[2] for b in cl]):>9.3f} {ms(t_cold):>9.3f} "
                f"{ms([d['solve_time_secs'] for d in warm]):>9.3f} {ms([p['solve_time_secs'] for p in plan]):>9.3f} "
                f"{100 * statistics.median(setup_cold):>6.1f}% "
                f"{statistics.median([a[1] for a in cv]) / statistics.median(t_cold):>5.0f}x "
                f"{statistics.median([a[1] for a in cv]) / statistics.median([p['solve_time_secs'] for p in plan]):>5.0f}x "
                f"{diff:>8.1e} "
                f"{statistics.median([b[4] for b in cl]):>3.0f}/{statistics.median([c['iterations'] for c in cold]):.0f}/{statistics.median([p['iterations'] for p in plan]):.0f}"
            )
        print(
            "cvxpy total: modelling + canonicalisation + Clarabel; clar.py solve: Clarabel's own "
            "solve_time; clar.py setup: DefaultSolver() construction; relaynet cold: fresh workspace "
            "per instance (setup included); warm: one workspace per N (pattern/solver reuse); "
            "plan: warm with --tol 1e-6; setup %cold: share of the cold solve before Clarabel's "
            "iterations; max |Δa_Δ|: cvxpy vs Clarabel-python vs relaynet cold and warm."
        )
        print()
        print("column generation (relaynet route --method colgen), median ms per solve")
        print(
            f"{'N':>3} {'inst':>5} {'links':>6} {'clar.py':>9} {'relaynet':>9} {'colgen':>9} {'colgen':>9} "
            f"{'clar.py':>7} {'rounds':>8} {'links':>11} {'max':>8} {'max':>8} {'max':>8}"
        )
        print(
            f"{'':>3} {'':>5} {'dense':>6} {'solve':>9} {'warm':>9} {'warm':>9} {'plan':>9} "
            f"{'/colgen':>7} {'med/max':>8} {'med/max':>11} {'|Δa_Δ|':>8} {'plan':>8} {'B-a_Δ':>8}"
        )
        for row in colgen_rows:
            print(row)
        print(
            "links dense: kept links; clar.py solve: Clarabel's own solve_time on the dense problem; "
            "relaynet warm: dense, one workspace per N; colgen warm / plan: column generation, tolerances "
            "1e-8 / 1e-6; rounds: solves of eq. (5) per instance; links: working set at the optimum; "
            "max |Δa_Δ|: colgen (plan: colgen at 1e-6) against relaynet's dense solve at 1e-8; "
            "B-a_Δ: the largest gap of colgen's certificate (its dual bound B minus its a_Δ)."
        )
        print()
        print(
            "the planner's solve: relaynet's interior-point method (relaynet route "
            + " ".join(planner_flags)
            + "), median ms per solve"
        )
        print(
            f"{'N':>3} {'inst':>5} {'links':>6} {'clar.py':>9} {'relaynet':>9} {'ipm':>9} {'ipm':>9} "
            f"{'plan':>7} {'clar.py':>8} {'clar.py':>8} {'iterations':>11} {'fall-':>5} {'max loss':>9} {'max loss':>9}"
        )
        print(
            f"{'':>3} {'':>5} {'dense':>6} {'solve':>9} {'plan':>9} {'plan':>9} {'colgen':>9} "
            f"{'/ipm':>7} {'/ipm':>8} {'/colgen':>8} {'plan/ipm':>11} {'backs':>5} {'ipm':>9} {'colgen':>9}"
        )
        for row in dense_rows:
            print(row)
        print(
            "relaynet plan: Clarabel at 1e-6; ipm plan: the same with relaynet's interior-point "
            f"method (src/routing/ipm.rs): a dense Newton solve up to {dense_max_links} links, "
            "the low-rank one (ipm/lowrank.rs) above; ipm colgen: the same with --method colgen; "
            "fallbacks: solves that went to Clarabel; max loss: the largest a_Δ given up against "
            "relaynet's dense solve at 1e-8 (it may not exceed 1e-4)."
        )
        if not ok:
            sys.exit(f"a_delta disagree by more than {args.tol} (column generation: {args.colgen_tol})")


if __name__ == "__main__":
    main()
