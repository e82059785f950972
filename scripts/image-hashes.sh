#!/bin/sh
# Prints one line per render of a fixed set, "name sha256", so that a
# refactoring can show its images bit-identical to before: run it on both
# trees and diff the outputs.
#
#   scripts/image-hashes.sh [COORDINATOR] > before.txt
#
# The set: phantom:64 and real scans from ../shared/data (cthead, headsq,
# brainsmall), shaded and unshaded, at views whose principal axis is x, y
# or z, serial and on 2 local workers (weighted, m3, m4), and an orbit. PFM
# output, so that every float of the image is hashed.
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
coord=${1:-$here/bin/coordinator}
data=${SW_DATA:-/work/shared/data}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM

# render NAME ARGS...: one image, its hash on stdout.
render() {
    name=$1; shift
    "$coord" render --quiet --size 128x128 --threads 2 --out "$tmp/$name.pfm" "$@"
    printf '%s %s\n' "$name" "$(sha256sum < "$tmp/$name.pfm" | cut -d' ' -f1)"
}

# Views: azimuth 0 (z), 90 (x), 30 and 135 (in between), elevation 70 (y).
views="a0:0:0 a30:30:0 a90:90:0 a135:135:20 e70:45:70"

scene() {
    sname=$1; shift
    for v in $views; do
        vn=${v%%:*}; rest=${v#*:}; az=${rest%%:*}; el=${rest#*:}
        render "$sname-$vn" "$@" --azimuth "$az" --elevation "$el"
        render "$sname-$vn-shade" "$@" --azimuth "$az" --elevation "$el" --shade
    done
}

scene phantom64 --volume phantom:64 --tf ramp
scene cthead --volume "$data/cthead.nhdr" --tf ct-skin
scene headsq --volume "$data/headsq.nhdr" --tf ct-bone
scene brainsmall --volume "$data/brainsmall.nhdr" --tf mr

# The cluster: the sheared partition methods on 2 workers, shaded and not,
# at views crossing the three axes; their images are the serial renderer's
# bit for bit.  m1 and m2 are left out: their split follows the workers'
# measured speeds and their partials agree to 1e-6 only, so their hashes
# differ from run to run of the same binary.
for p in weighted m3 m4; do
    for v in a0:0:0 a90:90:0 e70:45:70; do
        vn=${v%%:*}; rest=${v#*:}; az=${rest%%:*}; el=${rest#*:}
        for vol in phantom64:phantom:64:ramp cthead:$data/cthead.nhdr:ct-skin; do
            vname=${vol%%:*}; r=${vol#*:}; tf=${r##*:}; spec=${r%:*}
            render "w2-$p-$vname-$vn" --workers 2 --partition "$p" \
                --volume "$spec" --tf "$tf" --azimuth "$az" --elevation "$el"
            render "w2-$p-$vname-$vn-shade" --workers 2 --partition "$p" \
                --volume "$spec" --tf "$tf" --azimuth "$az" --elevation "$el" --shade
        done
    done
done

# An orbit on 2 workers, so that rows are sent across frames and axes.
"$coord" render --quiet --size 128x128 --threads 1 --workers 2 \
    --volume "$data/cthead.nhdr" --tf ct-skin --shade --elevation 30 \
    --orbit 12 --out "$tmp/orbit.pfm"
for f in "$tmp"/orbit_*.pfm; do
    printf '%s %s\n' "w2-orbit-$(basename "$f" .pfm)" "$(sha256sum < "$f" | cut -d' ' -f1)"
done
# The same orbit serial, for the serial = cluster check.
"$coord" render --quiet --size 128x128 --threads 2 \
    --volume "$data/cthead.nhdr" --tf ct-skin --shade --elevation 30 \
    --orbit 12 --out "$tmp/sorbit.pfm"
for f in "$tmp"/sorbit_*.pfm; do
    printf '%s %s\n' "serial-$(basename "$f" .pfm)" "$(sha256sum < "$f" | cut -d' ' -f1)"
done
