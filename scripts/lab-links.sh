#!/usr/bin/env bash
# scripts/lab-links.sh: issue 12's lab target, two builds alternated run by
# run on the lab test bed (scripts/lab) and on loopback, so that the machine's
# load falls on both.  Root only; not part of `make test`.
#
#   BASE=/path/to/old/bin scripts/lab-links.sh [ROUNDS]   (default 3)
#
# Each round runs, for each scene (bonsai ct-skin shaded 1024x1024 and cthead
# ct-bone 256x256, 24 views, `bench --threads 1`): the base build on the lab,
# this build (SW_BIN, default bin) on the lab, the base on loopback
# (--workers 2), this build on loopback.  The loopback runs go in the lab's
# coordinator cgroup (the workstations' CPU weight), so that other work on the
# machine weighs on them as little as on the lab's.  It brings up its own lab
# (2 workstations, --pin unless PIN=0, RATE default 1gbit) unless one is up under
# SWLAB_PREFIX/SWLAB_NET/SWLAB_STATE (default labxii, 10.84.0, /run/labxii),
# and takes it down at the end if it made it.  Every run's JSON goes to OUT
# (default build/lab-links); the last lines are one per run: the median
# frame, the serial median, and the medians over frames 3.. of the stages
# (plan, and of it the coordinator thread's CPU, merge, warp, waiting for
# the last strip, the slowest worker's render), KiB back and to the workers
# per frame, frames identical, drops, and the machine's softirq, system
# and busy CPU (ms a second, /proc/stat) across the run.  With --pin on a 2-core machine lab1
# shares core 0 with the coordinator (README, issue 12: the plan's wall
# time there was 3-6x its CPU); PIN=0 lets the scheduler place all three,
# as it does on loopback.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$(id -u)" = 0 ] || { echo "lab-links: needs root (scripts/lab)" >&2; exit 1; }
export SWLAB_PREFIX=${SWLAB_PREFIX:-labxii} SWLAB_NET=${SWLAB_NET:-10.84.0}
export SWLAB_STATE=${SWLAB_STATE:-/run/$SWLAB_PREFIX}
rounds=${1:-3}
new=$(cd "${SW_BIN:-bin}" && pwd)
base=${BASE:?BASE=/path/to/the other build\'s bin}
base=$(cd "$base" && pwd)
out=${OUT:-build/lab-links}
data=${DATA:-${SHEARWARP_DATA:-../shared/data}}
rate=${RATE:-1gbit}
mkdir -p "$out"
made=0
if ! scripts/lab status > /dev/null 2>&1 || [ ! -f "$SWLAB_STATE/count" ]; then
  pin=--pin; [ "${PIN:-1}" = 0 ] && pin=
  scripts/lab up --hosts 2 --rate "$rate" $pin > "$out/up.log"
  made=1
  trap 'scripts/lab down > /dev/null 2>&1 || true' EXIT
fi
# The coordinator's cgroup, as `scripts/lab run` makes it (v1 when the cpu
# controller is mounted there), with the same weight even before the first
# `run` made it: a loopback run at the default weight beside other labs'
# workstations was starved (serial frames 44-137 ms against 12).
if [ -d /sys/fs/cgroup/cpu ]; then
  cg=/sys/fs/cgroup/cpu/$SWLAB_PREFIX-coord
  mkdir -p "$cg"
  echo "${SWLAB_SHARES:-16384}" > "$cg/cpu.shares"
else
  cg=/sys/fs/cgroup/$SWLAB_PREFIX-coord
  mkdir -p "$cg"
  echo 1000 > "$cg/cpu.weight"
fi
BONSAI=(--volume "$data/bonsai.nhdr" --tf ct-skin --shade --size 1024x1024 --views 24 --no-reference)
CTHEAD=(--volume "$data/cthead.nhdr" --tf ct-bone --size 256x256 --views 24 --no-reference)
for r in $(seq 1 "$rounds"); do
  for scene in bonsai cthead; do
    if [ "$scene" = bonsai ]; then args=("${BONSAI[@]}"); else args=("${CTHEAD[@]}"); fi
    for where in lab loop; do
      for b in base new; do
        bin=$base; [ "$b" = new ] && bin=$new
        tag=$scene.$where.$b.$r
        echo "$tag $(date -u +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$out/load.txt"
        # The machine's CPU (all of it, every process and the kernel's
        # softirq, where veth, the bridge and tbf run) across the run.
        { date +%s.%N; head -1 /proc/stat; } > "$out/$tag.stat0"
        if [ "$where" = lab ]; then
          SWLAB_WORKER=$bin/worker scripts/lab run -- "$bin/coordinator" bench "${args[@]}" \
            --threads 1 --json > "$out/$tag.jsonl" 2> "$out/$tag.err" || true
        else
          ( echo "$BASHPID" > "$cg/cgroup.procs"
            exec "$bin/coordinator" bench "${args[@]}" --workers 2 --threads 1 --json ) \
            > "$out/$tag.jsonl" 2> "$out/$tag.err" || true
        fi
        { date +%s.%N; head -1 /proc/stat; } > "$out/$tag.stat1"
      done
    done
  done
done
python3 - "$out" <<'EOF'
import glob, json, os, statistics as S, sys
d = sys.argv[1]
def med(x): return S.median(x) if x else float('nan')
for f in sorted(glob.glob(d + '/*.jsonl')):
    fr, sm = [], None
    for l in open(f):
        try: o = json.loads(l)
        except ValueError: continue
        if o.get('type') == 'frame': fr.append(o)
        elif o.get('type') == 'summary': sm = o
    tag = os.path.basename(f)[:-6]
    if sm is None or len(fr) < 4:
        print(tag, 'no summary'); continue
    st = fr[3:]
    # The machine's jiffies across the run (user nice system idle iowait
    # irq softirq ...), as ms of CPU per second of wall time.
    try:
        a, b = ([l.split() for l in open(f[:-6] + x)] for x in ('.stat0', '.stat1'))
        secs = float(b[0][0]) - float(a[0][0])
        j = [int(y) - int(x) for x, y in zip(a[1][1:], b[1][1:])]
        hz = os.sysconf('SC_CLK_TCK')
        kern = '| softirq %4.0f sys %4.0f busy %5.0f ms/s' % (
            1000 * j[6] / hz / secs, 1000 * j[2] / hz / secs,
            1000 * (sum(j[:8]) - j[3] - j[4]) / hz / secs)
    except (OSError, IndexError, ValueError):
        kern = ''
    print('%-20s median %6.2f serial %6.2f | plan %5.2f (cpu %5.2f) merge %5.2f warp %5.2f wait %5.2f '
          'render %5.2f | KiB back %5.0f to %5.0f | identical %d/%d dropped %d %s' % (
          tag, sm['ms_median'], sm['serial_ms_median'],
          med([o['plan_ms'] for o in st]), med([o.get('plan_cpu_ms', float('nan')) for o in st]),
          med([o['merge_ms'] for o in st]),
          med([o['warp_ms'] for o in st]), med([o['wait_ms'] for o in st]),
          med([max(w['render_ms'] for w in o['workers']) for o in st]),
          med([o['bytes_from'] for o in st]) / 1024, med([o['bytes_to'] for o in st]) / 1024,
          sm['identical_frames'], sm['frames'], sm['dropped'], kern))
EOF
