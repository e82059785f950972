#!/usr/bin/env bash
# scripts/paper/lab.sh: the isolation method cross-checked on the lab test
# bed (scripts/lab): p = 1 .. PMAX workers really side by side, each held
# to SHARE% of a core, on 1 Gbit/s links, head (big), bench's orbit.
#
# The lab must be up with at least PMAX workstations at SHARE% (the caller
# brings it up and down: it is root's, and shared machines have other labs):
#   SWLAB_PREFIX=swpa SWLAB_NET=10.83.0 SWLAB_STATE=/run/swpa-state \
#     scripts/lab up --hosts 3 --rate 1gbit --cpu 50,50,50 --pin
#   SWLAB_... scripts/paper/lab.sh
#   SWLAB_... scripts/lab down
# Writes OUT/lab.tsv (one row per frame: p, method, view, wall ms, bytes to
# the workers, the workers' reported render ms, max and sum) and
# OUT/lab-calibration.txt (what the coordinator printed when each worker
# joined, and the same with one workstation at 100%, to check the share).
# model.py compares the frames with the isolation measurement's (when
# OUT/lab.tsv or its .gz is there).
#
#   PMAX=3 SHARE=50 METHODS=m4,weighted VOLUME=build/paper/data/head-big.nhdr
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${BIN:-bin}
OUT=${OUT:-docs/paper/data}
PMAX=${PMAX:-3}
VIEWS=${VIEWS:-48}
SHARE=${SHARE:-50}
METHODS=${METHODS:-m4,weighted}
VOLUME=${VOLUME:-build/paper/data/head-big.nhdr}
STATE=${SWLAB_STATE:-/run/${SWLAB_PREFIX:-swlab}}
[ -f "$STATE/hosts" ] || { echo "lab.sh: no lab at $STATE (scripts/lab up first)" >&2; exit 1; }
[ -f "$VOLUME" ] || { echo "lab.sh: no $VOLUME (scripts/paper/datasets.sh makes it)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tsv=$OUT/lab.tsv
cal=$OUT/lab-calibration.txt
{ echo "# uptime at start: $(uptime)"; echo "# $PMAX workstations at $SHARE% of a core, 1 Gbit/s; $(date -u)"; } > "$cal"
echo "# p method view ms bytes_to render_max render_sum" > "$tsv"
bench() {   # p method hostsfile frames-out
  scripts/lab run -- "$BIN/coordinator" bench --volume "$VOLUME" --tf ct-bone --shade --views "$VIEWS" \
    --threads 1 --pipeline 1 --no-reference --json --partition "$2" --hosts "$3" 2> "$tmp/err" > "$tmp/json"
  grep calibration "$tmp/err" | sed "s/^/p=$1 $2: /" >> "$cal"
  python3 - "$1" "$2" "$tmp/json" >> "$4" <<'EOF'
import json, sys
p, m = sys.argv[1], sys.argv[2]
for line in open(sys.argv[3]):
    r = json.loads(line)
    if r.get("type") != "frame":
        continue
    rs = [w["render_ms"] for w in r["workers"]]
    print("%s\t%s\t%d\t%.3f\t%d\t%.3f\t%.3f" % (p, m, r["view"], r["ms"], r["bytes_to"], max(rs), sum(rs)))
EOF
}
for p in $(seq 1 "$PMAX"); do
  { head -n 1 "$STATE/hosts"; grep -v '^#' "$STATE/hosts" | head -n "$p"; } > "$tmp/hosts$p"
  for m in ${METHODS//,/ }; do
    echo "lab.sh: p=$p $m" >&2
    bench "$p" "$m" "$tmp/hosts$p" "$tsv"
  done
done
# The share checked: one workstation at 100% calibrates, then back.
scripts/lab set 0 --cpu 100 > /dev/null
bench 1 m4 "$tmp/hosts1" /dev/null
sed -i '$ s/^p=1 m4:/100%:/' "$cal"
scripts/lab set 0 --cpu "$SHARE" > /dev/null
echo "# uptime at end: $(uptime)" >> "$cal"
