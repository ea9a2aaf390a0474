#!/usr/bin/env bash
# End-to-end check of scripts/slurm_bench.sh under a real Slurm (docs/slurm.md):
#
#   1. runs a tiny sweep unsharded (relaynet bench, no Slurm) as the reference;
#   2. submits it as a 3-task array plus a dependent merge (slurm_bench.sh submit);
#   3. kills task 0 (scancel) once it has written its first trial, and checks that the
#      merge job then refuses, naming shard 0;
#   4. resubmits task 0 alone with `sbatch --array=0` and a merge after it, and checks that
#      the task ran shard 0/3, kept the killed task's rows (--resume) and the merge
#      succeeded;
#   5. compares the merged CSV with the reference trial for trial on the deterministic
#      columns (variant, N, a_min, trial, seed, outcome, subtasks solved, tree nodes,
#      SOCP solves, samples; not wall times);
#   6. merges the shards and the unsharded CSV by hand and checks that bench-merge warns
#      of the duplicate trials.
#
#   scripts/slurm-check.sh            # uses the Slurm that sbatch reaches (SLURM_CONF)
#   scripts/slurm-check.sh --local    # starts scripts/slurm-local.sh for the check, stops it after
#
# The sweep is worlds/benchmark.toml, --robots 3,4 --rates 0.11 --trials 2
# --timeout-secs 20, one CPU per task, one trial at a time (a few minutes on two cores).
# Settings (environment): RELAYNET (the binary, else `relaynet` on PATH), CHECK_DIR (work
# directory; default a new /tmp/relaynet-slurm-check.XXXXXX, kept for inspection).
# Exit status 0 when every step holds, 1 otherwise.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BENCH="$ROOT/scripts/slurm_bench.sh"
say() { echo "slurm-check: $*"; }
fail() {
    echo "slurm-check: FAILED: $*" >&2
    exit 1
}

if [ "${1:-}" = --local ]; then
    conf="$("$ROOT/scripts/slurm-local.sh" start | sed -n 's/^export SLURM_CONF=//p')"
    [ -n "$conf" ] || fail "scripts/slurm-local.sh start did not start a cluster"
    export SLURM_CONF="$conf"
    trap '"$ROOT/scripts/slurm-local.sh" stop' EXIT
elif [ -n "${1:-}" ]; then
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
fi
command -v sbatch >/dev/null || fail "no sbatch: install Slurm, or run with --local"
sinfo -h >/dev/null 2>&1 || fail "sinfo cannot reach a slurmctld (set SLURM_CONF, or run with --local)"

if [ -n "${RELAYNET:-}" ]; then
    RELAYNET="$(realpath "$(command -v "$RELAYNET")")" || fail "RELAYNET is not an executable"
else
    RELAYNET="$(command -v relaynet)" || fail "relaynet is not on PATH: set RELAYNET"
fi
export RELAYNET
CHECK_DIR="${CHECK_DIR:-$(mktemp -d /tmp/relaynet-slurm-check.XXXXXX)}"
mkdir -p "$CHECK_DIR"
export OUT_DIR="$CHECK_DIR/sharded"
export WORLD="$ROOT/worlds/benchmark.toml" ROBOTS=3,4 RATES=0.11 TRIALS=2 TIMEOUT_SECS=20
export SEED=1 EXTRA="" SHARDS=3 CPUS_PER_TASK=1
say "relaynet $RELAYNET ($("$RELAYNET" --version)), work directory $CHECK_DIR"
say "cluster: $(sinfo -h -N -o '%N %T %c CPUs' | head -1)"

# The state of job ID (e.g. 12 or 12_0) as scontrol reports it.
state() { scontrol -o show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }

# Waits until job ID is in one of the states (|-separated), up to LIMIT seconds.
wait_state() {
    local id="$1" want="$2" limit="${3:-900}" s=""
    for ((t = 0; t < limit * 2; t++)); do
        s="$(state "$id")"
        [[ "|$want|" == *"|$s|"* ]] && {
            echo "$s"
            return 0
        }
        sleep 0.5
    done
    fail "job $id is '$s' after ${limit} s, expected $want"
}

data_rows() { if [ -f "$1" ]; then echo $(($(wc -l <"$1") - 1)); else echo 0; fi; }

say "1. the unsharded reference sweep"
"$RELAYNET" bench "$WORLD" --robots "$ROBOTS" --rates "$RATES" --trials "$TRIALS" \
    --timeout-secs "$TIMEOUT_SECS" --seed "$SEED" --jobs 1 \
    --out "$CHECK_DIR/unsharded/results.csv" >"$CHECK_DIR/unsharded.log" 2>&1 ||
    fail "the unsharded sweep failed; see $CHECK_DIR/unsharded.log"
say "   $(data_rows "$CHECK_DIR/unsharded/results.csv") trials in $CHECK_DIR/unsharded/results.csv"

say "2. submit 3 shards and a dependent merge"
read -r ARRAY MERGE1 < <("$BENCH" submit) || true
[ -n "${MERGE1:-}" ] || fail "slurm_bench.sh submit failed"
say "   array job $ARRAY, merge job $MERGE1"

say "3. kill task ${ARRAY}_0 after its first trial"
wait_state "${ARRAY}_0" RUNNING >/dev/null
for ((t = 0; t < 1800; t++)); do
    [ "$(data_rows "$OUT_DIR/shard-0.csv")" -ge 1 ] && break
    [ "$(state "${ARRAY}_0")" = RUNNING ] || break
    sleep 0.2
done
[ "$(state "${ARRAY}_0")" = RUNNING ] ||
    fail "task ${ARRAY}_0 ended ($(state "${ARRAY}_0")) before it could be killed"
scancel "${ARRAY}_0"
KILLED_STATE="$(wait_state "${ARRAY}_0" CANCELLED)"
KEPT="$(data_rows "$OUT_DIR/shard-0.csv")"
say "   ${ARRAY}_0 $KILLED_STATE with $KEPT trial(s) in shard-0.csv"
for i in 1 2; do
    s="$(wait_state "${ARRAY}_$i" "COMPLETED|FAILED|CANCELLED|TIMEOUT")"
    say "   ${ARRAY}_$i $s"
    [ "$s" = COMPLETED ] || fail "task ${ARRAY}_$i $s; see $OUT_DIR/logs/bench-${ARRAY}_$i.log"
done
M1_STATE="$(wait_state "$MERGE1" "COMPLETED|FAILED|CANCELLED")"
M1_LOG="$OUT_DIR/logs/bench-$MERGE1-merge.log"
say "   merge job $MERGE1 $M1_STATE: $(grep -h 'error' "$M1_LOG" || true)"
if [ "$M1_STATE" != FAILED ] || ! grep -q "shard(s) 0 of 3 have not finished" "$M1_LOG"; then
    fail "the merge after the killed task should have refused, naming shard 0; see $M1_LOG"
fi

say "4. resubmit task 0 alone (sbatch --array=0) and a merge after it"
# Only OUT_DIR and RELAYNET: the shard count and the sweep come from OUT_DIR/sweep.env.
RESUB="$(env -u SHARDS -u WORLD -u ROBOTS -u RATES -u TRIALS -u TIMEOUT_SECS -u SEED -u EXTRA \
    sbatch --parsable --array=0 --output="$OUT_DIR/logs/bench-%A_%a.log" "$BENCH")"
RESUB="${RESUB%%;*}"
MERGE2="$(sbatch --parsable --dependency="afterok:$RESUB" --job-name=relaynet-merge \
    --output="$OUT_DIR/logs/bench-%j-merge.log" "$BENCH" merge)"
MERGE2="${MERGE2%%;*}"
say "   task job ${RESUB}_0, merge job $MERGE2"
s="$(wait_state "${RESUB}_0" "COMPLETED|FAILED|CANCELLED|TIMEOUT")"
T_LOG="$OUT_DIR/logs/bench-${RESUB}_0.log"
say "   ${RESUB}_0 $s: $(grep -h 'count from' "$T_LOG" | sed 's/^slurm_bench: //'); $(grep -h '^ran ' "$T_LOG" || true)"
[ "$s" = COMPLETED ] || fail "the resubmitted task $s; see $T_LOG"
grep -q "shard 0/3 (count from the record)" "$T_LOG" || fail "the resubmitted task did not run shard 0/3; see $T_LOG"
grep -q "skipped $KEPT already in" "$T_LOG" || fail "the resubmitted task did not keep the killed task's $KEPT row(s); see $T_LOG"
s="$(wait_state "$MERGE2" "COMPLETED|FAILED|CANCELLED")"
M2_LOG="$OUT_DIR/logs/bench-$MERGE2-merge.log"
say "   merge job $MERGE2 $s: $(grep -h '^merged ' "$M2_LOG" || true)"
[ "$s" = COMPLETED ] || fail "the merge failed; see $M2_LOG"
grep -q "duplicate" "$M2_LOG" && fail "the merge dropped duplicates; see $M2_LOG"
say "   logs: $(find "$OUT_DIR/logs" -name '*.log' -printf '%f ' | tr ' ' '\n' | sort | tr '\n' ' ')"

say "5. merged vs unsharded, trial for trial"
python3 - "$CHECK_DIR/unsharded/results.csv" "$OUT_DIR/merged.csv" <<'EOF' || fail "the merged sweep differs from the unsharded one"
import csv, sys

COLUMNS = ["variant", "n_robots", "a_min", "trial", "seed", "outcome", "subtasks_solved",
           "tree_nodes", "socp_solves", "samples"]

def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {(r["variant"], r["n_robots"], r["a_min"], r["trial"]): [r[c] for c in COLUMNS] for r in rows}, len(rows)

ref, n_ref = load(sys.argv[1])
got, n_got = load(sys.argv[2])
print("   " + " ".join(COLUMNS) + "  (unsharded | merged)")
bad = 0
same_count = 0
for key in sorted(set(ref) | set(got)):
    a, b = ref.get(key), got.get(key)
    same = a == b
    bad += not same
    same_count += same
    print("   " + ("same  " if same else "DIFFER") + " " + " ".join(a or ["-"]) + (" | " + " ".join(b or ["-"]) if not same else ""))
if n_ref != len(ref) or n_got != len(got):
    print("   a file holds a trial twice")
    bad += 1
print(f"   {same_count} of {len(ref)} unsharded trials identical in {len(COLUMNS)} columns; "
      f"{len(got)} merged rows")
sys.exit(1 if bad else 0)
EOF

say "6. bench-merge warns of duplicate trials (the shards plus the whole sweep in one more file)"
DUP="$("$RELAYNET" bench-merge "$OUT_DIR"/shard-{0,1,2}.csv "$CHECK_DIR/unsharded/results.csv" \
    --out "$CHECK_DIR/dup/merged.csv" 2>&1 >/dev/null | grep '^warning: dropped' || true)"
say "   $DUP"
[[ "$DUP" == "warning: dropped $(data_rows "$CHECK_DIR/unsharded/results.csv") duplicate trial(s)"* ]] ||
    fail "no duplicate warning from bench-merge"

say "passed: array $ARRAY (task 0 killed: $KILLED_STATE), merge $MERGE1 refused ($M1_STATE), resubmitted task ${RESUB}_0 and merge $MERGE2 COMPLETED, merged = unsharded"
