#!/usr/bin/env bash
# Issue 3's targets, measured in one run per scene: our renderer against
# VolPack on cthead, engine and bonsai with a bone-like and a soft-tissue-like
# transfer function, 256x256, an orbit of 24 views; one thread, all cores,
# and a quality setting.  Needs `make bench-volpack`.  One JSON summary per
# line goes to the file named by $1 (default build/targets.jsonl).
set -u
out=${1:-build/targets.jsonl}
data=${SHEARWARP_DATA:-../shared/data}
views=${VIEWS:-24}
mkdir -p "$(dirname "$out")"
: > "$out"
for vol in cthead engine bonsai; do
  for tf in ct-bone ct-skin; do
    for cfg in "1|--threads 1" "all|" "quality|--threads 1 --supersample 3 --substeps 3"; do
      name=${cfg%%|*}; opts=${cfg#*|}
      vp=--with-volpack
      line=$(bin/coordinator bench --volume "$data/$vol.nhdr" --tf $tf --size 256x256 \
             --views "$views" --json --quiet $vp $opts | tail -1)
      echo "{\"scene\":\"$vol/$tf\",\"config\":\"$name\",\"summary\":$line}" >> "$out"
      echo "$vol $tf $name done" >&2
    done
  done
done
