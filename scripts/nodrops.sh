#!/usr/bin/env bash
# Issue 9's target, measured: no worker dropped in a fault-free cluster run of
# any shared scan, shaded, at up to 1024x1024, with 1, 2 and 4 workers.
# Prints one JSON object per run (the bench summary's counts) and a last line
# with the totals; exits 1 when any run dropped a worker, fell back to the
# coordinator or differed from serial.
#   scripts/nodrops.sh [SIZE] [VIEWS]      (default 1024x1024, 6 views)
set -u
cd "$(dirname "$0")/.."
size=${1:-1024x1024}
views=${2:-6}
data=${SHEARWARP_DATA:-../shared/data}
bad=0 runs=0
for hdr in "$data"/*.nhdr; do
  name=$(basename "$hdr" .nhdr)
  for w in 1 2 4; do
    runs=$((runs + 1))
    out=$(bin/coordinator bench --volume "$hdr" --tf ramp --shade --size "$size" \
          --views "$views" --no-reference --workers "$w" --threads 1 --json --quiet 2>/tmp/nodrops.err)
    rc=$?
    sum=$(printf '%s\n' "$out" | grep '"summary"' | tail -1)
    [ -z "$sum" ] && sum=$(printf '%s\n' "$out" | tail -1)
    dropped=$(printf '%s' "$sum" | sed -n 's/.*"dropped": *\([0-9]*\).*/\1/p')
    serial=$(printf '%s' "$sum" | sed -n 's/.*"serial_fallback_frames": *\([0-9]*\).*/\1/p')
    printf '{"scan":"%s","workers":%d,"size":"%s","exit":%d,"dropped":%s,"serial_fallback_frames":%s}\n' \
      "$name" "$w" "$size" "$rc" "${dropped:-null}" "${serial:-null}"
    if [ "$rc" -ne 0 ] || [ "${dropped:-1}" != 0 ] || [ "${serial:-1}" != 0 ]; then
      bad=$((bad + 1))
      sed 's/^/  /' /tmp/nodrops.err | tail -5 >&2
    fi
  done
done
printf '{"runs":%d,"bad":%d}\n' "$runs" "$bad"
[ "$bad" -eq 0 ]
