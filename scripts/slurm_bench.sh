#!/usr/bin/env bash
# Spread the Fig. 5 sweep over a Slurm job array, then merge the shards.
#
#   sbatch --array=0-15 scripts/slurm_bench.sh            # 16 shards
#   # when the array has finished (or as a dependent job):
#   MERGE=1 scripts/slurm_bench.sh                        # or: sbatch --dependency=afterok:<jobid> --export=ALL,MERGE=1 scripts/slurm_bench.sh
#
# Each array task runs `relaynet bench --shard I/M`: the trials whose global index is
# I mod M. Seeds depend only on (--seed, N, a_min, trial), so the shards together give
# exactly the rows of one unsharded run, and `relaynet bench-merge` gives the same summary
# and plots. A task that is pre-empted or times out can simply be resubmitted: `--resume`
# keeps the rows its CSV already holds.
#
# Settings (environment): WORLD, OUT_DIR, ROBOTS, RATES, TRIALS, TIMEOUT_SECS, SEED,
# EXTRA (more bench flags, e.g. "--simulate --ablation"), RELAYNET (the binary).
#
#SBATCH --job-name=relaynet-bench
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=24:00:00
#SBATCH --output=bench-%A_%a.log
set -euo pipefail

RELAYNET="${RELAYNET:-relaynet}"
WORLD="${WORLD:-worlds/benchmark.toml}"
OUT_DIR="${OUT_DIR:-bench-results}"
ROBOTS="${ROBOTS:-3..8}"
RATES="${RATES:-0.11,0.21,0.31,0.41,0.51,0.61}"
TRIALS="${TRIALS:-10}"
TIMEOUT_SECS="${TIMEOUT_SECS:-300}"
SEED="${SEED:-1}"
EXTRA="${EXTRA:-}"

mkdir -p "$OUT_DIR"

if [ "${MERGE:-0}" = 1 ]; then
    # shellcheck disable=SC2086
    exec "$RELAYNET" bench-merge "$OUT_DIR"/shard-*.csv --out "$OUT_DIR/merged.csv"
fi

: "${SLURM_ARRAY_TASK_ID:?run this as a Slurm array task (sbatch --array=0-M), or with MERGE=1}"
# SLURM_ARRAY_TASK_COUNT is the number of tasks in the array; with --array=0-(M-1) the
# task IDs are exactly the shard indices 0..M-1.
COUNT="${SLURM_ARRAY_TASK_COUNT:?}"
JOBS="${SLURM_CPUS_PER_TASK:-1}"

# shellcheck disable=SC2086
"$RELAYNET" bench "$WORLD" \
    --robots "$ROBOTS" --rates "$RATES" --trials "$TRIALS" \
    --timeout-secs "$TIMEOUT_SECS" --seed "$SEED" --jobs "$JOBS" \
    --shard "$SLURM_ARRAY_TASK_ID/$COUNT" \
    --out "$OUT_DIR/shard-$SLURM_ARRAY_TASK_ID.csv" --resume $EXTRA
