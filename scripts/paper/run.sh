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
#   REPEAT=1      measure every method at p = PS a second time the same way,
#                 into the kept repeat-*.tsv (the measurement's own spread,
#                 which model.py sets the model's error against); with
#                 REMEASURE, only those methods, their repeat rows replaced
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
mkdir -p "$OUT" "$KEEP"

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
fi
if [ "${REPEAT:-0}" = 1 ]; then
  # With REMEASURE, only those methods are repeated and their rows replaced,
  # so that both measurements of a case are of the same engine.
  rep=${REMEASURE:-$METHODS}
  BIN=$BIN OUT=$OUT/data scripts/paper/datasets.sh > /dev/null
  rm -f "$OUT"/repeat-*.tsv
  echo "# uptime at start of the repeat of $rep: $(uptime)" >> "$KEEP/machine.txt"
  measure_datasets "$rep" "$OUT/repeat-frames.tsv" "$OUT/repeat-workers.tsv"
  echo "# uptime at end of the repeat of $rep: $(uptime)" >> "$KEEP/machine.txt"
  for f in repeat-frames repeat-workers; do
    if [ -n "${REMEASURE:-}" ] && [ -s "$KEEP/$f.tsv.gz" ]; then
      { zcat "$KEEP/$f.tsv.gz" | awk -F'\t' -v m=",$rep," 'index(m, "," $2 ",") == 0'
        cat "$OUT/$f.tsv"; } | gzip -9c > "$OUT/$f.tsv.gz"
      mv "$OUT/$f.tsv.gz" "$KEEP/$f.tsv.gz"
    else
      gzip -9c "$OUT/$f.tsv" > "$KEEP/$f.tsv.gz"
    fi
  done
fi
python3 scripts/paper/selfcheck.py "$KEEP"
python3 scripts/paper/model.py "$KEEP" "$OUT" > "$OUT/results.md"
mv "$OUT/results.md" docs/paper/results.md
scripts/paper/plots.sh "$OUT" docs/paper
echo "paper: docs/paper/results.md, docs/paper/*.png (data: $KEEP)" >&2
