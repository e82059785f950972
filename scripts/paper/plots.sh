#!/usr/bin/env bash
# scripts/paper/plots.sh OUT DOCS: the figures of the README's "The paper's
# experiments" from model.py's tables (OUT/fig-*.dat), as gnuplot PNGs in
# the paper's style: time against processors, one line per method.
set -euo pipefail
OUT=${1:-build/paper}
DOCS=${2:-docs/paper}
mkdir -p "$DOCS"
command -v gnuplot >/dev/null || { echo "plots.sh: gnuplot is not installed (make deps)" >&2; exit 1; }
M="$OUT/fig-measured.dat"
X="$OUT/fig-model.dat"
# sel FILE DATASET METHOD [LINK]: the rows of one curve.
common='set terminal pngcairo size 640,480 font "Sans,10"; set grid; set key top right;
set style line 1 lc rgb "#1f77b4" pt 5 lw 2; set style line 2 lc rgb "#ff7f0e" pt 7 lw 2;
set style line 3 lc rgb "#2ca02c" pt 9 lw 2; set style line 4 lc rgb "#d62728" pt 11 lw 2;
set style line 5 lc rgb "#9467bd" pt 13 lw 2'
meas() {   # dataset column [points]: measured, one curve per method
  local d=$1 col=$2 style=${3:-linespoints} out="" i=1
  for m in m1 m2 m3 m4 weighted; do
    out="$out \"< awk '\$1==\\\"$d\\\" && \$2==\\\"$m\\\"' $M\" using 3:$col with $style ls $i title \"$m\","
    i=$((i + 1))
  done
  echo "${out%,}"
}
modl() {   # dataset link column [title suffix]: the model, one curve per method
  local d=$1 l=$2 col=${3:-5} suf=${4:-} out="" i=1
  for m in m1 m2 m3 m4 weighted; do
    local t="$m"
    [ -n "$suf" ] && t="$m $suf"
    out="$out \"< awk '\$1==\\\"$d\\\" && \$2==\\\"$m\\\" && \$3==\\\"$l\\\"' $X\" using 4:$col with lines ls $i dt 2 title \"$t\","
    i=$((i + 1))
  done
  echo "${out%,}"
}
panels() {   # what link: Table 1's six datasets, one panel each
  local what=$1 link=$2 i=0
  local names=(brain-small brain-big head-small head-middle head-big engine)
  local titles=("(a) brain (small)" "(b) brain (big)" "(c) head (small)" "(d) head (middle)"
                "(e) head (big)" "(f) engine")
  for d in "${names[@]}"; do
    if [ "$what" = measured ]; then
      echo "set title \"${titles[$i]}\"; plot $(meas "$d" 7 linespoints), $(modl "$d" "$link" 5 model)"
    else
      echo "set title \"${titles[$i]}\"; plot $(modl "$d" "$link")"
    fi
    i=$((i + 1))
  done
}
gnuplot <<GP
$common
set xlabel "processors"; set ylabel "time (ms)"; set xrange [1:32]; set key top right font ",8"
set output "$DOCS/fig7a-shearwarp.png"
set title "Fig. 7(a): shear-warp time, head (big) 256x256x225\\nmeasured (points, each worker alone) and the model (dashed, fitted on p <= 8)"
plot $(meas head-big 4 points), $(modl head-big 1g 6 model)
set output "$DOCS/fig7b-compositing.png"
set title "Fig. 7(b): compositing time (over + merge), head (big)\\nmeasured (points) and the model (dashed)"
plot $(meas head-big 5 points), $(modl head-big 1g 7 model)
set output "$DOCS/fig7c-communication.png"
set title "Communication time on 1 Gbit/s (link + the workers' message handling), head (big)\\nmeasured (points) and the model (dashed)"
plot $(meas head-big 6 points), $(modl head-big 1g 8 model)
GP
gnuplot <<GP
$common
set terminal pngcairo size 1200,760 font "Sans,9"
set output "$DOCS/fig8-total.png"
set multiplot layout 2,3 title "Fig. 8: total frame time on 1 Gbit/s: measured to 8 (points, each worker alone), the model to 256 (dashed, fitted on p <= 8); head (big) also measured at 16, 32, 64"
set xlabel "processors"; set ylabel "time (ms)"; set logscale xy 2; set xrange [1:256]; set key top left font ",7"
$(panels measured 1g)
unset multiplot
GP
gnuplot <<GP
$common
set terminal pngcairo size 1200,420 font "Sans,9"
set output "$DOCS/fig-model-headbig.png"
set multiplot layout 1,3 title "Head (big): the cost model to 256 processors (fitted on p <= 8; points: measured, each worker alone)"
set logscale xy 2; set xlabel "processors"; set ylabel "time (ms)"; set xrange [1:256]
set title "machines like this one, 1 Gbit/s"; plot $(meas head-big 7 points), $(modl head-big 1g)
set title "machines like this one, 10 Gbit/s"; plot $(modl head-big 10g)
set key top left
set title "the SP2 (CPU x110, 40 MB/s, 40 us)"; plot $(modl head-big sp2), \
  "< awk '\$1==\"head-big\" && \$2==\"m4\" && \$3==\"sp2paper\"' $X" using 4:5 with lines ls 4 dt 3 title "m4, paper's structure", \
  "< awk '\$1==\"head-big\" && \$2==\"weighted\" && \$3==\"sp2paper\"' $X" using 4:5 with lines ls 5 dt 3 title "weighted, paper's structure", \
  "< echo 32 75" using 1:2 with points pt 3 ps 2 lc rgb "black" title "the paper: 75 ms at 32"
unset multiplot
GP
gnuplot <<GP
$common
set terminal pngcairo size 1200,760 font "Sans,9"
set output "$DOCS/fig-model-all.png"
set multiplot layout 2,3 title "The cost model to 256 machines like this one on 10 Gbit/s (total, ms; 1 Gbit/s is in Fig. 8)"
set logscale xy 2; set xlabel "processors"; set ylabel "time (ms)"; set xrange [1:256]
$(panels model 10g)
unset multiplot
GP
GV="$OUT/fig-validate.dat"
gnuplot <<GP
$common
set output "$DOCS/fig-validate.png"
set title "Model fitted on p <= 3: predicted against measured total, p = 4, 6, 8\n(median frames of the five measurements; bars: their range)"
set xlabel "measured (ms)"; set ylabel "predicted (ms)"; set logscale xy; set key top left
plot "< awk '\$1!~/#/ && \$3==4' $GV" using 4:5:7:8 with xerrorbars ls 1 title "p = 4", \
     "< awk '\$1!~/#/ && \$3==6' $GV" using 4:5:7:8 with xerrorbars ls 2 title "p = 6", \
     "< awk '\$1!~/#/ && \$3==8' $GV" using 4:5:7:8 with xerrorbars ls 3 title "p = 8", \
     x with lines lc rgb "black" title "exact", 1.15*x with lines dt 2 lc rgb "gray" title "+-15%", \
     x/1.15 with lines dt 2 lc rgb "gray" notitle
GP
ls "$DOCS"/*.png >&2
