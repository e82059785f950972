#!/bin/sh
# Issue 12's loopback targets, two builds alternated run by run (README,
# "The strips through shared memory"): bench's orbit of bonsai shaded
# 1024^2 and cthead ct-bone 256^2 on 2 local workers and on 1 (1 thread
# each), each bench alternating the serial renderer itself, and then
# scripts/loop-cpu.c's CPU a frame of the same configurations.
#
#   BASE=/path/to/other/tree scripts/loop-cpu-ab.sh [RUNS]
#
# BASE is a built tree (bin/coordinator, build/loop-cpu by
# scripts/loop-cpu.sh); this tree is run with its default --transport
# (auto: shm for forked workers), and with TCP=1 also with --transport tcp.
# One line a run: arm, scene, workers, the bench summary's median ms,
# serial median, ratio, identical frames, drops, re-issues, transport, and
# the CPU a frame (coordinator, workers, serial); `uptime` before each round.
set -eu
cd "$(dirname "$0")/.."
BASE=${BASE:?set BASE to a built tree to compare with}
RUNS=${1:-3}
D=$(cd "${SW_DATA:-../shared/data}" && pwd)
here=$(pwd)
summary() {   # stdin: bench --json; one line of the summary's numbers
    python3 -c '
import json, sys
s = [json.loads(l) for l in sys.stdin if l.startswith("{")]
s = [x for x in s if x.get("type") == "summary"][-1]
w = s.get("cpu_workers_ms", [])
print("ms %.2f serial %.2f ratio %.3f identical %d/%d dropped %d reissued %d transport %s "
      "cpu coord %.2f workers %s serial %.2f" % (s["ms_median"], s["serial_ms_median"],
      s["ratio_median"], s["identical_frames"], s["frames"], s["dropped"], s["reissued"],
      s.get("transport", "tcp"), s["cpu_coordinator_ms"], "+".join("%.2f" % x for x in w),
      s["cpu_serial_ms"]))'
}
bench() {   # tree scene workers [extra]
    tree=$1 scene=$2 nw=$3; shift 3
    case $scene in
    bonsai) set -- --volume "$D/bonsai.nhdr" --tf ct-skin --shade --size 1024x1024 "$@" ;;
    cthead) set -- --volume "$D/cthead.nhdr" --tf ct-bone --size 256x256 "$@" ;;
    esac
    (cd "$tree" && bin/coordinator bench "$@" --views 24 --no-reference --workers "$nw" \
        --threads 1 --quiet --json 2>/dev/null) | summary
}
loopcpu() {   # tree scene workers [transport]
    tree=$1 scene=$2 nw=$3 tr=${4:-auto}
    case $scene in
    bonsai) a="$D/bonsai.nhdr ct-skin 1024 1 24 2" ;;
    cthead) a="$D/cthead.nhdr ct-bone 256 0 24 6" ;;
    esac
    # shellcheck disable=SC2086
    (cd "$tree" && LOOPCPU_TRANSPORT=$tr build/loop-cpu $a "$nw" 3 2>/dev/null) |
        sed -n 's/^serial 1 thread, per frame: wall [0-9.]* ms, CPU \([0-9.]*\).*/serial_cpu \1/p;
                s/^cluster, per frame: \(.*\)/\1/p' | tr '\n' ' '
    echo
}
# Runs `$1 SCENE WORKERS` for every scene and worker count of a round.
each_case() {
    for scene in bonsai cthead; do
        for nw in 2 1; do
            "$1" "$scene" "$nw"
        done
    done
}
bench_case() {
    echo "bench base $1 $2: $(bench "$BASE" "$1" "$2")"
    echo "bench this $1 $2: $(bench "$here" "$1" "$2")"
    if [ "${TCP:-0}" = 1 ]; then
        echo "bench tcp  $1 $2: $(bench "$here" "$1" "$2" --transport tcp)"
    fi
}
cpu_case() {
    echo "cpu base $1 $2: $(loopcpu "$BASE" "$1" "$2")"
    echo "cpu this $1 $2: $(loopcpu "$here" "$1" "$2" auto)"
}
for r in $(seq "$RUNS"); do
    echo "# round $r, $(date -u +%H:%M:%S) UTC, $(uptime | sed 's/.*load/load/')"
    each_case bench_case
done
for r in $(seq "$RUNS"); do
    echo "# loop-cpu round $r, $(date -u +%H:%M:%S) UTC, $(uptime | sed 's/.*load/load/')"
    each_case cpu_case
done
