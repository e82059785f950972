#!/bin/sh
# Two threads against one (issue 13, item 4), in one command:
#
#   scripts/threads-scaling.sh [ROUNDS] [-- BENCH OPTIONS...]
#
# Runs `coordinator bench --json --no-reference` ROUNDS times (default 3)
# each way, alternated so that a change in the machine's load or speed
# falls on both: --threads 1, --threads 2, and --threads 1 pinned to each
# of the first two CPUs (taskset), since the two cores of a virtual machine
# need not be equally fast, and two threads cannot beat the faster one by
# more than 1 + fast/slow.  The scene defaults to the issue's: bonsai,
# ct-skin, shaded, 1024x1024, 24 views.  Prints each run's median frame
# time and, over the rounds, the medians and these ratios:
#
#   ratio      1 thread (unpinned) / 2 threads   (the target: >= 1.85)
#   bound      what 2 threads would take on these two cores if nothing were
#              lost: 1 / (1/t_cpu0 + 1/t_cpu1), and bound / 2 threads
#
# On a loaded machine the wall times mean little.  SW_RT=1 runs every bench
# under SCHED_FIFO (chrt -f 20, root only), which puts the other processes
# behind it for the few seconds it runs: use it only where that is fine.
# COORD (default bin/coordinator) and SW_DATA (default ../shared/data)
# choose the binary and the scans.  COORD_BASE, another build's
# coordinator, adds a 2-thread run of it to every round and prints this
# build's 2-thread frame over it: a change measured against its base in the
# same minutes.
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
coord=${COORD:-$here/bin/coordinator}
data=${SW_DATA:-$here/../shared/data}
rounds=3
if [ $# -gt 0 ] && [ "$1" != "--" ]; then
    rounds=$1
    shift
fi
[ $# -gt 0 ] && [ "$1" = "--" ] && shift
case $rounds in
    ''|*[!0-9]*) echo "threads-scaling: ROUNDS must be a number, got '$rounds'" >&2; exit 2 ;;
esac
if [ $# -eq 0 ]; then
    set -- --volume "$data/bonsai.nhdr" --tf ct-skin --shade --size 1024x1024 --views 24
fi
[ -x "$coord" ] || { echo "threads-scaling: no $coord (run make)" >&2; exit 1; }
base=${COORD_BASE:-}
[ -z "$base" ] || [ -x "$base" ] || { echo "threads-scaling: COORD_BASE $base is not executable" >&2; exit 1; }

rt=""
if [ "${SW_RT:-0}" = 1 ]; then
    command -v chrt > /dev/null || { echo "threads-scaling: SW_RT=1 needs chrt" >&2; exit 1; }
    rt="chrt -f 20"
fi
pin=""
if command -v taskset > /dev/null && [ "$(getconf _NPROCESSORS_ONLN)" -ge 2 ]; then
    pin=1
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM

# run NAME THREADS [CPU [BINARY]]: one bench, its median frame ms appended
# to $tmp/NAME.
run() {
    name=$1 threads=$2 cpu=${3:-} bin=${4:-$coord}
    if [ -n "$cpu" ]; then
        $rt taskset -c "$cpu" "$bin" bench --json --no-reference --quiet --threads "$threads" \
            $args > "$tmp/out"
    else
        $rt "$bin" bench --json --no-reference --quiet --threads "$threads" $args > "$tmp/out"
    fi
    ms=$(sed -n 's/.*"type":"summary".*"ms_median":\([0-9.eE+-]*\).*/\1/p' "$tmp/out")
    [ -n "$ms" ] || { echo "threads-scaling: bench gave no summary" >&2; exit 1; }
    echo "$ms" >> "$tmp/$name"
    printf '  %-18s %8.2f ms\n' "$name" "$ms"
}

# The bench options, word-split as given (paths with spaces are not supported).
args="$*"
echo "threads-scaling: $rounds rounds of: bench $args ($(uptime | sed 's/.*load/load/'))"
i=0
while [ "$i" -lt "$rounds" ]; do
    i=$((i + 1))
    echo "round $i"
    run t1 1
    run t2 2
    [ -z "$base" ] || run t2_base 2 "" "$base"
    if [ -n "$pin" ]; then
        run t1_cpu0 1 0
        run t1_cpu1 1 1
    fi
done

median() {
    sort -g "$tmp/$1" | awk '{ v[NR] = $1 } END { if (NR % 2) print v[(NR + 1) / 2];
                                                 else print (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}
t1=$(median t1)
t2=$(median t2)
echo "medians over $rounds rounds ($(uptime | sed 's/.*load/load/')):"
awk -v a="$t1" -v b="$t2" 'BEGIN { printf "  1 thread %.2f ms, 2 threads %.2f ms: ratio %.3f (target 1.85)\n", a, b, a / b }'
if [ -n "$pin" ]; then
    c0=$(median t1_cpu0)
    c1=$(median t1_cpu1)
    awk -v a="$c0" -v b="$c1" -v t="$t2" 'BEGIN {
        bound = 1 / (1 / a + 1 / b); fast = a < b ? a : b
        printf "  1 thread on cpu0 %.2f ms, on cpu1 %.2f ms (cpu1/cpu0 speed %.3f)\n", a, b, a / b
        printf "  bound for 2 threads on these cores %.2f ms: 2 threads reach %.3f of it;\n", bound, bound / t
        printf "  against the faster core alone: %.3f (at most %.3f on these cores)\n", fast / t, fast / bound
    }'
fi
if [ -n "$base" ]; then
    tb=$(median t2_base)
    awk -v a="$t2" -v b="$tb" 'BEGIN { printf "  2 threads: %.2f ms, COORD_BASE %.2f ms: %.3f of the base\n", a, b, a / b }'
fi
