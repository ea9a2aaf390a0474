#!/usr/bin/env bash
# Spread the Fig. 5 sweep over a Slurm job array, then merge the shards (docs/slurm.md).
#
#   SHARDS=16 scripts/slurm_bench.sh submit     # checks the request, submits 16 tasks + a merge
#   scripts/slurm_bench.sh resubmit 5           # re-runs shard 5 of the 16, then merges again
#   scripts/slurm_bench.sh merge                # merges the shards by hand
#
# or with sbatch directly:
#
#   sbatch --array=0-15 scripts/slurm_bench.sh                  # shards 0..15 of 16
#   sbatch --array=5 scripts/slurm_bench.sh                     # shard 5 of the same 16
#   sbatch --dependency=afterany:JOBID scripts/slurm_bench.sh merge
#
# Array task I runs `relaynet bench --shard I/M --resume` into OUT_DIR/shard-I.csv: the
# trials whose global index is I mod M. Seeds depend only on (SEED, N, a_min, trial), so
# the M shards together give exactly the rows of one unsharded run, and the merge gives
# the same summary and plots. The first submission records the sweep (its settings and M)
# in OUT_DIR/sweep.env; every later task, resubmission and merge of that OUT_DIR reads M
# and the settings from there, so `sbatch --array=K` runs shard K of the original M, and
# a setting that differs from the record is an error. With no record, M is SHARDS, or the
# size of an array 0-(M-1) with M >= 2. A task that was killed, pre-empted or timed out
# is simply resubmitted: `--resume` keeps the rows its CSV already holds. A task that
# finishes writes OUT_DIR/shard-I.done; the merge reads exactly shard-0.csv ..
# shard-(M-1).csv and refuses while a shard has not finished.
#
# Sweep settings (environment, recorded): WORLD, ROBOTS, RATES, TRIALS, TIMEOUT_SECS, SEED,
# EXTRA (more bench flags, e.g. "--simulate --ablation"), SHARDS (M; `submit` default 4).
# Other settings: OUT_DIR (default bench-results), RELAYNET (the binary; default
# `relaynet` on PATH). Resources of `submit`/`resubmit`: CPUS_PER_TASK (default 1; each
# task runs that many trials at once), MEM (--mem), TIME_LIMIT (--time), PARTITION,
# SBATCH_ARGS (more sbatch flags). With sbatch directly, give them as sbatch flags
# (-c N, --mem, -t, -p) or sbatch's SBATCH_* variables: this file asks for nothing
# beyond Slurm's defaults (one CPU per task), so it fits any node.
#
#SBATCH --job-name=relaynet-bench
set -euo pipefail

KEYS=(WORLD ROBOTS RATES TRIALS TIMEOUT_SECS SEED EXTRA SHARDS)
declare -A DEFAULT=(
    [WORLD]=worlds/benchmark.toml
    [ROBOTS]=3..8
    [RATES]="0.11,0.21,0.31,0.41,0.51,0.61"
    [TRIALS]=10
    [TIMEOUT_SECS]=300
    [SEED]=1
    [EXTRA]=""
    [SHARDS]=""
)
# Run from a checkout (not from Slurm's copy of this file), the default world is the
# checkout's, whatever the working directory.
HERE="$(dirname "$(realpath "$0")")"
[ -f "$HERE/../worlds/benchmark.toml" ] && DEFAULT[WORLD]="$HERE/../worlds/benchmark.toml"

say() { echo "slurm_bench: $*" >&2; }
die() {
    say "error: $*"
    exit 1
}

OUT_DIR="$(realpath -m "${OUT_DIR:-bench-results}")"
RECORD="$OUT_DIR/sweep.env"
JOBS_FILE="$OUT_DIR/jobs"

# Reads the record into REC.
declare -A REC=()
read_record() {
    [ -f "$RECORD" ] || return 0
    local line
    while IFS= read -r line; do
        [ -z "$line" ] || [ "${line:0:1}" = "#" ] && continue
        REC["${line%%=*}"]="${line#*=}"
    done <"$RECORD"
}

# Sets each of KEYS from the environment, else the record, else the default. A value set in
# the environment that differs from the record is an error.
resolve() {
    read_record
    local k v
    for k in "${KEYS[@]}"; do
        if [ -n "${!k+x}" ]; then
            v="${!k}"
            [ "$k" = WORLD ] && v="$(realpath -m "$v")"
            if [ -n "${REC[$k]+x}" ] && [ "${REC[$k]}" != "$v" ]; then
                die "$k='$v' differs from the sweep recorded in $RECORD ($k='${REC[$k]}'): unset $k, or use another OUT_DIR"
            fi
        elif [ -n "${REC[$k]+x}" ]; then
            v="${REC[$k]}"
        else
            v="${DEFAULT[$k]}"
            [ "$k" = WORLD ] && v="$(realpath -m "$v")"
        fi
        printf -v "$k" '%s' "$v"
    done
}

valid_shards() { [[ "$1" =~ ^[1-9][0-9]*$ ]] || die "SHARDS='$1' is not a positive whole number"; }

# Writes the record (all of KEYS) unless it exists.
write_record() {
    mkdir -p "$OUT_DIR"
    [ -f "$RECORD" ] && return 0
    local tmp="$RECORD.tmp.$$" k
    {
        echo "# The sweep of this directory, recorded by scripts/slurm_bench.sh."
        for k in "${KEYS[@]}"; do echo "$k=${!k}"; done
    } >"$tmp"
    mv "$tmp" "$RECORD"
    say "recorded the sweep ($SHARDS shards) in $RECORD"
}

# Sets RELAYNET to the binary's absolute path and says where it came from.
find_relaynet() {
    local from
    if [ -n "${RELAYNET:-}" ]; then
        from=RELAYNET
        local given="$RELAYNET"
        RELAYNET="$(command -v "$given" || true)"
        if [ -z "$RELAYNET" ] || [ ! -x "$RELAYNET" ]; then
            die "RELAYNET='$given' is not an executable: set it to the relaynet binary (e.g. target/release/relaynet)"
        fi
    else
        from=PATH
        RELAYNET="$(command -v relaynet || true)"
        [ -n "$RELAYNET" ] || die "relaynet is not on PATH: set RELAYNET to the binary (e.g. target/release/relaynet after cargo build --release)"
    fi
    RELAYNET="$(realpath "$RELAYNET")"
    export RELAYNET
    say "relaynet: $RELAYNET (from $from; $("$RELAYNET" --version))"
}

# sbatch flags for the resources, from the environment.
resource_flags() {
    FLAGS=(--cpus-per-task="${CPUS_PER_TASK:-1}")
    [ -n "${MEM:-}" ] && FLAGS+=(--mem="$MEM")
    [ -n "${TIME_LIMIT:-}" ] && FLAGS+=(--time="$TIME_LIMIT")
    [ -n "${PARTITION:-}" ] && FLAGS+=(--partition="$PARTITION")
    # shellcheck disable=SC2206
    [ -n "${SBATCH_ARGS:-}" ] && FLAGS+=($SBATCH_ARGS)
    return 0
}

# The array jobs of this sweep that Slurm still has queued or running, colon-separated.
queued_jobs() {
    [ -f "$JOBS_FILE" ] || return 0
    local ids
    ids="$(awk '$1 == "array" { print $2 }' "$JOBS_FILE" | paste -sd,)"
    [ -n "$ids" ] || return 0
    squeue -h -t PENDING,RUNNING,SUSPENDED,CONFIGURING,COMPLETING -j "$ids" -o %A 2>/dev/null |
        sort -u | paste -sd: || true
}

# Submits array ARRAY (e.g. 0-15 or 5) and a merge job after it and after the sweep's other
# queued jobs. The request is checked first; the sweep is recorded only once it passes.
submit_array() {
    local array="$1" script
    script="$(realpath "$0")"
    command -v sbatch >/dev/null || die "sbatch is not on PATH (no Slurm here?)"
    find_relaynet
    resource_flags
    local check
    if ! check="$(sbatch --test-only --array="$array" "${FLAGS[@]}" "$script" 2>&1)"; then
        die "Slurm cannot run the tasks as requested (${FLAGS[*]}): ${check##*error: } (set CPUS_PER_TASK, MEM, TIME_LIMIT or PARTITION to fit the nodes)"
    fi
    write_record
    mkdir -p "$OUT_DIR/logs"
    local others job merge
    others="$(queued_jobs)"
    export OUT_DIR
    job="$(sbatch --parsable --export=ALL --array="$array" "${FLAGS[@]}" --job-name=relaynet-bench \
        --output="$OUT_DIR/logs/bench-%A_%a.log" "$script")"
    job="${job%%;*}"
    echo "array $job" >>"$JOBS_FILE"
    merge="$(sbatch --parsable --export=ALL --dependency="afterany:$job${others:+:$others}" \
        "${FLAGS[@]}" --cpus-per-task=1 --job-name=relaynet-merge \
        --output="$OUT_DIR/logs/bench-%j-merge.log" "$script" merge)"
    merge="${merge%%;*}"
    echo "merge $merge" >>"$JOBS_FILE"
    say "submitted shard(s) $array of $SHARDS as job $job (logs $OUT_DIR/logs/bench-${job}_I.log)"
    say "submitted the merge as job $merge, after job $job${others:+ and ${others//:/, }} ($OUT_DIR/logs/bench-$merge-merge.log -> $OUT_DIR/merged.csv)"
    echo "$job $merge"
}

cmd_submit() {
    resolve
    [ -n "$SHARDS" ] || SHARDS=4
    valid_shards "$SHARDS"
    submit_array "0-$((SHARDS - 1))"
}

cmd_resubmit() {
    [ $# -ge 1 ] || die "resubmit which shard(s)? e.g. scripts/slurm_bench.sh resubmit 5 (or 3,5)"
    [ -f "$RECORD" ] || die "no sweep recorded in $RECORD: submit it first (or set OUT_DIR)"
    resolve
    local list="${*// /,}" k
    for k in ${list//,/ }; do
        if ! [[ "$k" =~ ^[0-9]+$ ]] || [ "$k" -ge "$SHARDS" ]; then
            die "shard '$k' is not one of 0..$((SHARDS - 1))"
        fi
    done
    submit_array "$list"
}

cmd_task() {
    local index="$SLURM_ARRAY_TASK_ID" from
    resolve
    if [ -n "$SHARDS" ]; then
        from="the record"
        [ -n "${REC[SHARDS]+x}" ] || from="SHARDS"
    elif [ "${SLURM_ARRAY_TASK_MIN:-}" = 0 ] && [ "${SLURM_ARRAY_TASK_COUNT:-0}" -ge 2 ] &&
        [ "$SLURM_ARRAY_TASK_MAX" = $((SLURM_ARRAY_TASK_COUNT - 1)) ]; then
        SHARDS="$SLURM_ARRAY_TASK_COUNT"
        from="the array 0-$SLURM_ARRAY_TASK_MAX"
    else
        die "how many shards? no sweep is recorded in $RECORD and the array (${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?}, ${SLURM_ARRAY_TASK_COUNT:-?} task(s)) is not a whole 0-(M-1): set SHARDS=M"
    fi
    valid_shards "$SHARDS"
    [ "$index" -lt "$SHARDS" ] || die "array task $index is not a shard of $SHARDS (0..$((SHARDS - 1)))"
    write_record
    find_relaynet
    local jobs="${SLURM_CPUS_PER_TASK:-1}"
    local csv="$OUT_DIR/shard-$index.csv" done="$OUT_DIR/shard-$index.done"
    say "job ${SLURM_ARRAY_JOB_ID:-?}_$index: shard $index/$SHARDS (count from $from), $jobs job(s) -> $csv"
    rm -f "$done"
    # shellcheck disable=SC2086
    "$RELAYNET" bench "$WORLD" \
        --robots "$ROBOTS" --rates "$RATES" --trials "$TRIALS" \
        --timeout-secs "$TIMEOUT_SECS" --seed "$SEED" --jobs "$jobs" \
        --shard "$index/$SHARDS" --out "$csv" --resume $EXTRA
    echo "finished by job ${SLURM_ARRAY_JOB_ID:-?}_$index on $(date -Is)" >"$done"
}

cmd_merge() {
    [ -f "$RECORD" ] || die "no sweep recorded in $RECORD (set OUT_DIR; to merge other files, run relaynet bench-merge FILES --out merged.csv)"
    resolve
    local files=() unfinished=() i
    for ((i = 0; i < SHARDS; i++)); do
        files+=("$OUT_DIR/shard-$i.csv")
        [ -f "$OUT_DIR/shard-$i.done" ] || unfinished+=("$i")
    done
    if [ ${#unfinished[@]} -gt 0 ]; then
        local list
        list="$(
            IFS=,
            echo "${unfinished[*]}"
        )"
        die "shard(s) $list of $SHARDS have not finished (no shard-I.done in $OUT_DIR): scripts/slurm_bench.sh resubmit $list"
    fi
    find_relaynet
    say "merging shard-0.csv .. shard-$((SHARDS - 1)).csv of $OUT_DIR"
    exec "$RELAYNET" bench-merge "${files[@]}" --out "$OUT_DIR/merged.csv"
}

MODE="${1:-}"
[ -z "$MODE" ] && [ "${MERGE:-0}" = 1 ] && MODE=merge
[ -z "$MODE" ] && [ -n "${SLURM_ARRAY_TASK_ID:-}" ] && MODE=task
case "$MODE" in
submit) cmd_submit ;;
resubmit)
    shift
    cmd_resubmit "$@"
    ;;
merge) cmd_merge ;;
task)
    : "${SLURM_ARRAY_TASK_ID:?a task runs as a Slurm array task (sbatch --array=0-M)}"
    cmd_task
    ;;
*)
    sed -n '2,/^#SBATCH/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
    ;;
esac
