#!/usr/bin/env bash
# The lab test (issue 11): the cluster over ssh on two workstations of
# scripts/lab (network namespaces, tbf-shaped links, cpu cgroups), part of
# `make test`.  It prints cmocka's summary lines, so tests/run.sh counts it:
#
#   lab_bench   a few frames of a small scene through `scripts/lab run --
#               coordinator bench`: exit status 0, both workers joined over
#               ssh, every frame bit-identical to the serial renderer, none
#               rendered by the coordinator alone;
#   lab_faults  a longer orbit with lab1's link cut (`ip link set DEV down`)
#               for 1.5 s and then back up, and lab0's CPU quota changed
#               (100% -> 50% -> 100%) while it runs: exit status 0 and every
#               frame there and bit-identical;
#   lab_down    `scripts/lab down` leaves no namespace, link, cgroup or sshd.
#
# It needs root, network namespaces, a cgroup cpu controller and sshd
# (`scripts/lab check`); without them it says "skipped: why" and exits 0,
# except under CI=true, where that is a failure.  The lab is its own (prefix
# swlt, 10.77.1.0/24, state in /run/swlt), so a lab of scripts/lab's defaults
# that is up stays up; concurrent runs of this test wait for each other.
set -u
cd "$(dirname "$0")/.." || exit 1
bin=${SW_BIN:-bin}
export SWLAB_PREFIX=swlt SWLAB_NET=10.77.1 SWLAB_STATE=/run/swlt
lab=scripts/lab
tests=(lab_bench lab_faults lab_down)
out=build/lab-test
passed=0 failed=0 failures=()

echo "[==========] Running ${#tests[@]} test(s)."
skip() {
  echo "lab: skipped: $*"
  echo "[  SKIPPED ] ${#tests[@]} test(s)."
  echo "[==========] ${#tests[@]} test(s) run."
  echo "[  PASSED  ] 0 test(s)."
  exit 0
}
fail_all() {
  echo "lab: $*"
  echo "[==========] ${#tests[@]} test(s) run."
  echo "[  PASSED  ] 0 test(s)."
  echo "[  FAILED  ] ${#tests[@]} test(s), listed below:"
  exit 1
}

if ! why=$($lab check 2>&1); then
  why=$(echo "$why" | paste -sd ';' | sed 's/;/; /g')
  if [ "${CI:-}" = true ]; then fail_all "CI=true and the lab cannot run: $why"; fi
  skip "$why"
fi
for b in coordinator worker; do
  [ -x "$bin/$b" ] || fail_all "no $bin/$b (build with make)"
done
mkdir -p "$out"

# One lab test at a time on this machine (the names and addresses are fixed).
exec 9> /run/swlt.lock
flock -w 120 9 || fail_all "another lab test holds /run/swlt.lock"
# A crashed run may have left its lab: remove it, then always clean up.
$lab down > /dev/null 2>&1 || true
trap '$lab down > /dev/null 2>&1 || true' EXIT

result() {   # name, 0 or a reason
  if [ "$2" = 0 ]; then
    echo "[       OK ] $1"; passed=$((passed + 1))
  else
    echo "lab: $1: $2"
    echo "[  FAILED  ] $1"; failed=$((failed + 1)); failures+=("$1")
  fi
}

# A field of the bench's summary object (numbers and booleans).
sfield() {   # file, field
  grep '"type":"summary"' "$1" 2>/dev/null | head -1 | sed -n "s/.*\"$2\":\([^,}]*\).*/\1/p"
}

# Checks a bench --json file: frames, identical frames, exit status.
# Prints a reason, or 0.
check_bench() {   # file, views, rc
  local f=$1 views=$2 rc=$3 reasons=() frames ident bad
  frames=$(grep -c '"type":"frame"' "$f")
  ident=$(grep '"type":"frame"' "$f" | grep -c '"identical":true')
  bad=$(grep '"type":"frame"' "$f" | grep '"identical":false' | sed -n 's/.*"view":\([0-9]*\).*/\1/p' |
        head -10 | paste -sd,)
  [ "$rc" = 0 ] || reasons+=("bench exit status $rc")
  grep -q '"type":"summary"' "$f" || reasons+=("no summary")
  [ "$frames" = "$views" ] || reasons+=("$frames of $views frames")
  [ -z "$bad" ] || reasons+=("frames $bad differ from the serial renderer")
  [ "$ident" = "$views" ] || reasons+=("$ident of $views frames identical")
  [ "$(sfield "$f" identical_frames)" = "$views" ] || reasons+=("identical_frames $(sfield "$f" identical_frames)")
  if [ ${#reasons[@]} = 0 ]; then echo 0; else (IFS=';'; echo "${reasons[*]}"); fi
}

summary() {   # file: one line on the run
  local f=$1 max indrops
  max=$(sed -n 's/.*"type":"frame".*"ms":\([0-9.]*\),.*/\1/p' "$f" | sort -n | tail -1)
  indrops=$(sed -n 's/.*"type":"frame".*"dropped":\([0-9]*\),.*/\1/p' "$f" | awk '{s += $1} END {print s + 0}')
  echo "lab:   $(grep -c '"type":"frame"' "$f") frames, median $(sfield "$f" ms_median) ms, max ${max:-?} ms;" \
       "join $(sfield "$f" join_ms) ms; $(sfield "$f" identical_frames) identical;" \
       "$(sfield "$f" dropped) dropped (summary), $indrops in frames;" \
       "$(sfield "$f" serial_fallback_frames) frames by the coordinator alone"
}

# Waits (up to 20 s) until a worker runs in every namespace.
wait_workers() {
  local t i ok
  for ((t = 0; t < 200; t++)); do
    ok=1
    for i in 0 1; do
      ip netns pids "swlt$i" 2>/dev/null | paste -sd, | xargs -r ps -o comm= -p 2>/dev/null |
        grep -qx worker || ok=0
    done
    [ "$ok" = 1 ] && return 0
    sleep 0.1
  done
  return 1
}

start=$(date +%s)
if ! $lab up --hosts 2 --rate 1gbit --cpu 100,100 > "$out/up.log" 2>&1; then
  cat "$out/up.log"
  fail_all "scripts/lab up failed"
fi
B=(--volume phantom:64 --tf ramp --threads 1 --no-reference --json --quiet)

# ---- lab_bench ----
echo "[ RUN      ] lab_bench"
views=6
$lab run -- "$bin/coordinator" bench "${B[@]}" --size 192x192 --views "$views" \
  > "$out/bench.jsonl" 2> "$out/bench.err"
rc=$?
why=$(check_bench "$out/bench.jsonl" "$views" "$rc")
if [ "$why" = 0 ]; then
  w=()
  [ "$(sfield "$out/bench.jsonl" workers)" = 2 ] || w+=("$(sfield "$out/bench.jsonl" workers) workers, not 2")
  [ "$(sfield "$out/bench.jsonl" serial_fallback_frames)" = 0 ] || w+=("frames by the coordinator alone")
  for h in lab0 lab1; do
    grep -q "\"name\":\"$h#0\",\"strips\":[1-9]" "$out/bench.jsonl" || w+=("$h rendered no strip")
  done
  if [ ${#w[@]} -gt 0 ]; then why=$(IFS=';'; echo "${w[*]}"); fi
fi
[ "$why" = 0 ] || tail -5 "$out/bench.err"
summary "$out/bench.jsonl" 2>/dev/null
result lab_bench "$why"

# ---- lab_faults ----
echo "[ RUN      ] lab_faults"
# At least 10 s of frames by lab_bench's fastest (cluster and serial frames
# alternate), so that the faults fall inside the orbit on a fast machine too.
views=$(awk -v a="$(sfield "$out/bench.jsonl" ms_min)" -v b="$(sfield "$out/bench.jsonl" serial_ms_median)" \
  'BEGIN { p = a + b; if (p < 0.1) p = 0.1; v = int(10000 / p); if (v < 1000) v = 1000; if (v > 10000) v = 10000; print v }')
$lab run -- "$bin/coordinator" bench "${B[@]}" --size 192x192 --views "$views" \
  > "$out/faults.jsonl" 2> "$out/faults.err" &
bench=$!
why=0
if ! wait_workers; then
  why="the workers did not start within 20 s"
else
  sleep 0.5
  $lab set lab1 --link down > /dev/null
  sleep 1.5
  $lab set lab0 --cpu 50 > /dev/null
  sleep 0.7
  $lab set lab0 --cpu 100 > /dev/null
  # Issue 11: 5 s after the cut, with the link still down, lab1's worker
  # (its peer timeout, 4 s) and its ssh session are gone.
  sleep 2.8
  left=$(ip netns pids swlt1 2>/dev/null | paste -sd, | xargs -r ps -o comm= -p 2>/dev/null |
    grep -c -e '^worker$' -e '^sshd$')
  [ "$left" -le 1 ] || why="lab1's cut-off worker or ssh session still runs 5 s after the cut"
  $lab set lab1 --link up > /dev/null
  kill -0 "$bench" 2>/dev/null || why="the orbit ended before the faults were over (make it longer)"
fi
wait "$bench"
rc=$?
sleep 0.5
# Informational (issue 11 wants it gone within 5 s): the cut-off worker.
if ip netns pids swlt1 2>/dev/null | paste -sd, | xargs -r ps -o comm= -p 2>/dev/null | grep -qx worker; then
  echo "lab:   lab1's cut-off worker is still running 0.5 s after the run"
fi
if [ "$why" = 0 ]; then why=$(check_bench "$out/faults.jsonl" "$views" "$rc"); fi
# The cut is found by the silence rule (500 ms), busy or not, not by a
# strip deadline (issue 11).
if [ "$why" = 0 ] && ! grep -q "dropping worker lab1#0.*silent for" "$out/faults.err"; then
  why="lab1's cut was not found by the silence rule: $(grep -m1 'dropping worker lab1' "$out/faults.err")"
fi
[ "$why" = 0 ] || tail -5 "$out/faults.err"
summary "$out/faults.jsonl" 2>/dev/null
grep -E "dropped|lost|silent|overdue" "$out/faults.err" | head -3 | sed 's/^/lab:   /'
result lab_faults "$why"

# ---- lab_down ----
echo "[ RUN      ] lab_down"
sshd_pids=$(cat /run/swlt/sshd*.pid 2>/dev/null | paste -sd' ')
why=0
if ! $lab down > "$out/down.log" 2>&1; then
  why="scripts/lab down failed: $(paste -sd' ' "$out/down.log")"
else
  left=""
  ip netns list | grep -q '^swlt' && left="$left namespaces"
  ip -o link show | grep -q ': swlt' && left="$left links"
  compgen -G "/sys/fs/cgroup/cpu/swlt*" > /dev/null && left="$left cgroups"
  [ -e /run/swlt ] && left="$left state"
  for p in $sshd_pids; do
    if [ -r "/proc/$p/cmdline" ] && grep -q swlt "/proc/$p/cmdline"; then left="$left sshd($p)"; fi
  done
  pgrep -f "/run/swlt/sshd" > /dev/null && left="$left sshd"
  [ -z "$left" ] || why="left over:$left"
fi
result lab_down "$why"

echo "lab: $(( $(date +%s) - start )) s"
echo "[==========] ${#tests[@]} test(s) run."
echo "[  PASSED  ] $passed test(s)."
if [ "$failed" -gt 0 ]; then
  echo "[  FAILED  ] $failed test(s), listed below:"
  for f in "${failures[@]}"; do echo "[  FAILED  ] $f"; done
  exit 1
fi
exit 0
