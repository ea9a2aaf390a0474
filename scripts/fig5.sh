#!/usr/bin/env bash
# The Fig. 5 grid of docs/bench/README.md: runs every trial as its own one-trial
# `relaynet bench` command, in lanes, heavy cells first, then merges the trial files into
# one summary and its plots with `relaynet bench-merge`.
#
#   scripts/fig5.sh [--out DIR] [--lanes K] [--shard I/M] [--all-trials] [--merge-only]
#                   [--spread-rate A] [--bin PATH] [--world WORLD] [--dry-run]
#
#   --out DIR       one CSV per trial, DIR/nN-aA-tT.csv (default runs/fig5 in the
#                   repository); the merge goes to DIR.csv, DIR.summary.csv and
#                   DIR.{fig5b,fig5c,solved}.svg
#   --lanes K       trials run side by side, one core each (default 2)
#   --shard I/M     run only every M-th trial of the queue, starting at the I-th (0-based),
#                   for M machines that share the work; each writes its own trial files,
#                   so copy them into one DIR and run --merge-only there
#   --all-trials    10 trials in every cell; by default the 7 cells that no team of their
#                   size solves (N = 3 at 0.41-0.61, N = 4 at 0.51 and 0.61, N = 5 and 6
#                   at 0.61) get trial 0 only, as in docs/bench/grid/
#   --merge-only    only merge the trial files already in DIR
#   --spread-rate A the a_min of the Fig. 5c plot (default 0.41)
#   --bin PATH      the relaynet binary (default: the release build of this checkout,
#                   $CARGO_TARGET_DIR or target/, else `relaynet` on PATH)
#   --world WORLD   default worlds/benchmark.toml
#   --dry-run       print the trial commands and stop
#
# Every trial uses the paper's budget, 300 s per subtask, ε = 0.8 and the world's seed.
# A trial whose file already holds its row is skipped (each command has --resume), so an
# interrupted run continues where it stopped. The exit code is 0 when every trial ran
# and the merge succeeded, 1 otherwise.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

out="$root/runs/fig5"
lanes=2
shard_i=0
shard_m=1
all_trials=0
merge_only=0
spread=0.41
bin=""
world="$root/worlds/benchmark.toml"
dry=0

die() { echo "fig5.sh: $*" >&2; exit 2; }
need() { [ $# -ge 2 ] || die "$1 needs a value"; }
while [ $# -gt 0 ]; do
    case "$1" in
        --out) need "$@"; out="$2"; shift 2 ;;
        --lanes) need "$@"; lanes="$2"; shift 2 ;;
        --shard) need "$@"; shard_i="${2%/*}"; shard_m="${2#*/}"; shift 2 ;;
        --all-trials) all_trials=1; shift ;;
        --merge-only) merge_only=1; shift ;;
        --spread-rate) need "$@"; spread="$2"; shift 2 ;;
        --bin) need "$@"; bin="$2"; shift 2 ;;
        --world) need "$@"; world="$2"; shift 2 ;;
        --dry-run) dry=1; shift ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument $1 (see scripts/fig5.sh --help)" ;;
    esac
done
[[ "$lanes" =~ ^[1-9][0-9]*$ ]] || die "--lanes $lanes: give a positive whole number"
[[ "$shard_i" =~ ^[0-9]+$ && "$shard_m" =~ ^[1-9][0-9]*$ ]] && [ "$shard_i" -lt "$shard_m" ] \
    || die "--shard $shard_i/$shard_m: give I/M with 0 <= I < M"
[ -f "$world" ] || die "no world file at $world"

if [ -z "$bin" ]; then
    bin="${CARGO_TARGET_DIR:-$root/target}/release/relaynet"
    if [ ! -x "$bin" ]; then
        bin="$(command -v relaynet || true)"
    fi
fi
[ -n "$bin" ] && [ -x "$bin" ] || \
    die "no relaynet binary: run \`cargo build --release\` in $root, or pass --bin PATH"

out="${out%/}"

merge() {
    shopt -s nullglob
    # Only trial files (nN-aA-tT.csv), never a summary left by an interrupted trial.
    local kept=() f
    for f in "$out"/n*-a*-t*.csv; do
        case "$f" in *.summary.csv) ;; *) kept+=("$f") ;; esac
    done
    [ ${#kept[@]} -gt 0 ] || die "no trial files in $out"
    echo "fig5.sh: merging ${#kept[@]} trial files into $out.csv" >&2
    "$bin" bench-merge "${kept[@]}" --out "$out.csv" --spread-rate "$spread"
}

if [ "$merge_only" = 1 ]; then
    merge
    exit 0
fi

# The cells, heavy first: a_min from high to low, and at each a_min the smaller teams
# (the harder ones) first. "1" marks the cells that no team of their size solves.
queue=()
for rate in 0.61 0.51 0.41 0.31 0.21 0.11; do
    for n in 3 4 5 6 7 8; do
        unsolved=0
        case "$n@$rate" in
            3@0.41|3@0.51|3@0.61|4@0.51|4@0.61|5@0.61|6@0.61) unsolved=1 ;;
        esac
        trials=10
        if [ "$unsolved" = 1 ] && [ "$all_trials" = 0 ]; then trials=1; fi
        for ((t = 0; t < trials; t++)); do queue+=("$n $rate $t"); done
    done
done

mine=()
for k in "${!queue[@]}"; do
    if [ $((k % shard_m)) -eq "$shard_i" ]; then mine+=("${queue[$k]}"); fi
done

trial_cmd() {
    local n="$1" rate="$2" t="$3"
    printf '%s\n' "$bin" bench "$world" --robots "$n" --rates "$rate" --trials 10 \
        --shard "$t/10" --timeout-secs 300 --confidence 0.8 --jobs 1 --resume \
        --out "$out/n$n-a$rate-t$t.csv"
}

if [ "$dry" = 1 ]; then
    for job in "${mine[@]}"; do
        # shellcheck disable=SC2086
        trial_cmd $job | paste -sd' '
    done
    exit 0
fi

mkdir -p "$out"
echo "fig5.sh: ${#mine[@]} of ${#queue[@]} trials (shard $shard_i/$shard_m) in $lanes lane(s) into $out/" >&2

run_one() {
    local n="$1" rate="$2" t="$3"
    local stem="$out/n$n-a$rate-t$t"
    local cmd
    mapfile -t cmd < <(trial_cmd "$n" "$rate" "$t")
    if "${cmd[@]}" >"$stem.log" 2>&1; then
        # The per-trial summary and plots are derived; the merge makes the real ones.
        rm -f "$stem.summary.csv" "$stem.fig5b.svg" "$stem.fig5c.svg" "$stem.solved.svg" "$stem.log"
        echo "fig5.sh: done N = $n, a_min = $rate, trial $t" >&2
    else
        echo "fig5.sh: FAILED N = $n, a_min = $rate, trial $t (see $stem.log)" >&2
        return 1
    fi
}

failed=0
running=0
for job in "${mine[@]}"; do
    if [ "$running" -ge "$lanes" ]; then
        wait -n || failed=$((failed + 1))
        running=$((running - 1))
    fi
    # shellcheck disable=SC2086
    run_one $job &
    running=$((running + 1))
done
while [ "$running" -gt 0 ]; do
    wait -n || failed=$((failed + 1))
    running=$((running - 1))
done

if [ "$shard_m" -gt 1 ]; then
    echo "fig5.sh: shard $shard_i/$shard_m finished ($failed failed); merge all shards' files with --merge-only" >&2
else
    merge || failed=$((failed + 1))
fi
if [ "$failed" -gt 0 ]; then
    echo "fig5.sh: $failed trial command(s) failed; run the script again to retry them" >&2
    exit 1
fi
