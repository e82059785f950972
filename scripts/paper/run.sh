#!/usr/bin/env bash
# scripts/paper/run.sh (make paper): the paper's experiments, end to end.
#
#  1. datasets.sh: Table 1's datasets from the shared scans.
#  2. measure (measure.c): for each dataset, m1-m4 and weighted, p = 1, 2, 3,
#     4, 6, 8: an orbit of VIEWS views, each frame RUNS times with every
#     engine timed alone (see measure.c), into build/paper/frames.tsv and
#     workers.tsv; and the partitions alone for p = 16 .. 256 (plan-*.tsv).
#     Head (big) is also measured the same way at p = BEYOND (16, 32, 64;
#     one run of each frame), to check the model beyond the range it is
#     validated on (beyond-*.tsv).
#     And head (big), m3/m4/weighted at p = 1, 2, 3, on the 48-view orbit of
#     the lab cross-check (scripts/paper/lab.sh, run by hand as root: its
#     lab.tsv and lab-calibration.txt are kept in docs/paper/data).
#     The tables are kept, gzipped, in docs/paper/data (the study's data).
#  3. model.py: the frame times on a network, the cost model's fit on p <= 3,
#     its check on p = 4, 6, 8, the extrapolation: docs/paper/results.md.
#  4. plots.sh: gnuplot PNGs into docs/paper/.
#
#   REUSE=1       no measuring: the model and plots from docs/paper/data
#   REMEASURE=m2  measure only these methods again (p = PS and head-big at
#                 BEYOND) and every partition alone, their rows replacing
#                 theirs in the kept tables, the uptime appended to
#                 machine.txt (how m2 was measured again for issue 16)
#   REPEAT=N      measure every method at p = PS N more times the same way,
#                 into the kept repeat-*.tsv, repeat2-*.tsv, ... repeatN-*.tsv
#                 (REPEAT=1: repeat-*.tsv alone).  model.py fits and checks
#                 the model on each frame's median measurement of all of them
#                 (measurements.py) and sets its error against their spread.
#                 With REMEASURE, only those methods, their repeat rows
#                 replaced.  Whatever is measured drops its rows from the
#                 kept repeats past N (a full measurement: those tables),
#                 so that every measurement of a case is of one engine.
#   VIEWS=8 RUNS=3 PS=1,2,3,4,6,8
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${BIN:-bin}
MEASURE=${MEASURE:-build/release/paper/measure}
OUT=${OUT:-build/paper}
VIEWS=${VIEWS:-8}
RUNS=${RUNS:-3}
PS=${PS:-1,2,3,4,6,8}
BIG=${BIG:-1,2,3,4,6,8,16,32,64,128,256}
BEYOND=${BEYOND:-16,32,64}
METHODS=${METHODS:-m1,m2,m3,m4,weighted}
KEEP=${KEEP:-docs/paper/data}
TABLES="frames workers plan-frames plan-workers formulas beyond-frames beyond-workers lab-iso-frames lab-iso-workers"
REPEAT=${REPEAT:-0}
case $REPEAT in ''|*[!0-9]*) echo "run.sh: REPEAT=$REPEAT: a number of repeats (0, 1, 2, ...)" >&2; exit 2;; esac
mkdir -p "$OUT" "$KEEP"

# repeat_name I: the tables of the I-th repeat (measurements.py reads them
# in this order): repeat, repeat2, repeat3, ...
repeat_name() { if [ "$1" = 1 ]; then echo repeat; else echo "repeat$1"; fi; }

# drop_repeats METHODS: the kept repeats past REPEAT lose the rows of METHODS
# (all of them: the tables go), which were just measured again: a case's
# measurements must all be of one engine.
drop_repeats() {
  local i=$((REPEAT + 1)) pre
  while pre=$(repeat_name "$i"); [ -e "$KEEP/$pre-frames.tsv.gz" ] || [ -e "$KEEP/$pre-workers.tsv.gz" ]; do
    for f in "$pre-frames" "$pre-workers"; do
      [ -e "$KEEP/$f.tsv.gz" ] || continue
      if [ -n "$1" ]; then
        zcat "$KEEP/$f.tsv.gz" | awk -F'\t' -v m=",$1," 'index(m, "," $2 ",") == 0' | gzip -9c > "$OUT/$f.tsv.gz"
        mv "$OUT/$f.tsv.gz" "$KEEP/$f.tsv.gz"
      else
        rm -f "$KEEP/$f.tsv.gz"
      fi
    done
    echo "run.sh: $KEEP/$pre-*.tsv.gz: ${1:-every method} dropped (measured again now, and REPEAT=$REPEAT stops short of repeat $i)" >&2
    i=$((i + 1))
  done
}

# measure_datasets METHODS FRAMES WORKERS [PLAN SUFFIX]: every dataset at
# p = PS, RUNS runs a view; with PLAN, also the partitions alone of every
# method at p = BIG, into PLAN{formulas,plan-frames,plan-workers}.tsvSUFFIX.
measure_datasets() {
  local methods=$1 frames=$2 workers=$3 plan=${4:-} suf=${5:-}
  tail -n +2 "$OUT/data/datasets.tsv" | while IFS=$'\t' read -r name file tf made; do
    echo "paper: measuring $name ($file, tf $tf, $methods)" >&2
    "$MEASURE" --volume "$file" --tf "$tf" --shade --name "$name" --methods "$methods" \
      --workers "$PS" --views "$VIEWS" --runs "$RUNS" "$frames" "$workers"
    if [ -n "$plan" ]; then
      "$MEASURE" --volume "$file" --tf "$tf" --shade --name "$name" --methods "$METHODS" \
        --workers "$BIG" --views "$VIEWS" --plan-only --formulas "${plan}formulas.tsv$suf" \
        "${plan}plan-frames.tsv$suf" "${plan}plan-workers.tsv$suf"
    fi
  done
}

if [ -n "${REMEASURE:-}" ]; then
  [ -s "$KEEP/frames.tsv.gz" ] || { echo "run.sh: REMEASURE needs the kept tables in $KEEP" >&2; exit 1; }
  BIN=$BIN OUT=$OUT/data scripts/paper/datasets.sh > /dev/null
  NEW=$OUT/remeasure
  rm -rf "$NEW"; mkdir -p "$NEW"
  echo "# uptime at start of measuring $REMEASURE again: $(uptime)" >> "$NEW/machine.txt"
  measure_datasets "$REMEASURE" "$NEW/frames.tsv" "$NEW/workers.tsv" "$NEW/"
  "$MEASURE" --volume "$OUT/data/head-big.nhdr" --tf ct-bone --shade --name head-big --methods "$REMEASURE" \
    --workers "$BEYOND" --views "$VIEWS" --runs 1 "$NEW/beyond-frames.tsv" "$NEW/beyond-workers.tsv"
  echo "# uptime at end of measuring $REMEASURE again: $(uptime)" >> "$NEW/machine.txt"
  # The methods measured again replace their rows; the partitions are new.
  for f in frames workers beyond-frames beyond-workers; do
    { zcat "$KEEP/$f.tsv.gz" | awk -F'\t' -v m=",$REMEASURE," 'index(m, "," $2 ",") == 0'
      cat "$NEW/$f.tsv"; } | gzip -9c > "$NEW/$f.tsv.gz"
  done
  for f in plan-frames plan-workers formulas; do
    gzip -9c "$NEW/$f.tsv" > "$NEW/$f.tsv.gz"
  done
  for f in frames workers beyond-frames beyond-workers plan-frames plan-workers formulas; do
    mv "$NEW/$f.tsv.gz" "$KEEP/$f.tsv.gz"
  done
  cat "$NEW/machine.txt" >> "$KEEP/machine.txt"
  drop_repeats "$REMEASURE"
elif [ "${REUSE:-0}" != 1 ] || [ ! -s "$KEEP/frames.tsv.gz" ]; then
  BIN=$BIN OUT=$OUT/data scripts/paper/datasets.sh > /dev/null
  rm -f "$OUT"/*.tsv.tmp
  { echo "# uptime at start: $(uptime)"; echo "# $(nproc) cores; $(date -u)"; } > "$OUT/machine.txt"
  measure_datasets "$METHODS" "$OUT/frames.tsv.tmp" "$OUT/workers.tsv.tmp" "$OUT/" .tmp
  echo "paper: measuring head-big at p = $BEYOND" >&2
  "$MEASURE" --volume "$OUT/data/head-big.nhdr" --tf ct-bone --shade --name head-big --methods "$METHODS" \
    --workers "$BEYOND" --views "$VIEWS" --runs 1 "$OUT/beyond-frames.tsv.tmp" "$OUT/beyond-workers.tsv.tmp"
  echo "paper: measuring head-big on the lab cross-check's orbit" >&2
  "$MEASURE" --volume "$OUT/data/head-big.nhdr" --tf ct-bone --shade --name head-big --methods m3,m4,weighted \
    --workers 1,2,3 --views 48 --runs "$RUNS" "$OUT/lab-iso-frames.tsv.tmp" "$OUT/lab-iso-workers.tsv.tmp"
  echo "# uptime at end: $(uptime)" >> "$OUT/machine.txt"
  for f in $TABLES; do
    mv "$OUT/$f.tsv.tmp" "$OUT/$f.tsv"
    gzip -9c "$OUT/$f.tsv" > "$KEEP/$f.tsv.gz"
  done
  cp "$OUT/machine.txt" "$OUT/data/datasets.tsv" "$KEEP/"
  drop_repeats ""
fi
if [ "$REPEAT" -gt 0 ]; then
  # With REMEASURE, only those methods are repeated and their rows replaced,
  # so that every measurement of a case is of the same engine.
  rep=${REMEASURE:-$METHODS}
  BIN=$BIN OUT=$OUT/data scripts/paper/datasets.sh > /dev/null
  for i in $(seq 1 "$REPEAT"); do
    pre=$(repeat_name "$i")
    rm -f "$OUT/$pre"-*.tsv
    echo "# uptime at start of the repeat $i ($pre) of $rep: $(uptime)" >> "$KEEP/machine.txt"
    measure_datasets "$rep" "$OUT/$pre-frames.tsv" "$OUT/$pre-workers.tsv"
    echo "# uptime at end of the repeat $i ($pre) of $rep: $(uptime)" >> "$KEEP/machine.txt"
    for f in "$pre-frames" "$pre-workers"; do
      if [ -n "${REMEASURE:-}" ] && [ -s "$KEEP/$f.tsv.gz" ]; then
        { zcat "$KEEP/$f.tsv.gz" | awk -F'\t' -v m=",$rep," 'index(m, "," $2 ",") == 0'
          cat "$OUT/$f.tsv"; } | gzip -9c > "$OUT/$f.tsv.gz"
        mv "$OUT/$f.tsv.gz" "$KEEP/$f.tsv.gz"
      else
        gzip -9c "$OUT/$f.tsv" > "$KEEP/$f.tsv.gz"
      fi
    done
  done
fi
python3 scripts/paper/selfcheck.py "$KEEP"
python3 scripts/paper/model.py "$KEEP" "$OUT" > "$OUT/results.md"
mv "$OUT/results.md" docs/paper/results.md
scripts/paper/plots.sh "$OUT" docs/paper
echo "paper: docs/paper/results.md, docs/paper/*.png (data: $KEEP)" >&2
