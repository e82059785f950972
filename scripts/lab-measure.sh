#!/usr/bin/env bash
# scripts/lab-measure.sh: issue 11's measurements on the lab test bed
# (scripts/lab), not part of `make test`.  Root only; a few minutes.  It
# builds its own lab (3 workstations, SWLAB_PREFIX swlm on 10.77.2.0/24) and
# removes it at the end, and prints one JSON object per line per measurement:
#
#   link      the shaped rate as measured (scripts/lab probe), each way
#   login     one `ssh labI true` (the part of joining that is ssh's and the login shell's)
#   scene     cthead ct-bone 256x256 and bonsai ct-skin shaded 1024x1024 at 1 Gbit/s and
#             100 Mbit/s on 1-3 workstations: join, frame times, bytes per frame
#             (first frame and the rest), drops (summary, per frame, and as logged on
#             stderr, which counts the warm-up frame's), frames by the
#             coordinator alone, identical frames
#   method    weighted, m3, m4 with CPU quotas 100/25 and 100/50/25 (cthead and bonsai, 1 Gbit/s):
#             median frame, imbalance, each worker's share of the scanlines
#   quota     a quota change mid-run (lab1 100% -> 25% -> 100%, weighted; cthead and
#             bonsai, RUNS times each, default 3): from bench's per-frame records, the
#             frame each change hit and the frames until lab1's planned share stays
#             within 10% (and 20%) of the new speeds for 5 frames, and how it swings
#             after; then the medians over the runs.  The new speeds are measured in
#             isolation just before each run (type "quota_iso"): lab0 alone at 100%,
#             lab1 alone at 100% and at 25%, each the cost of its frames over their
#             time (a worker kept busy by the pipeline, so the orbit's rate), and lab1's
#             target share is its rate at the new quota over the sum with lab0's.
#   fault     link cut (partition) and SIGKILL of lab1's worker mid-run, 3 workstations:
#             time from the fault to the drop, slow frames, frames right, whether the
#             cut-off worker is still alive after 5 s
#
# ONLY=method,quota runs just those parts (link, scene, method, quota, fault).
# SWLAB_PREFIX, SWLAB_NET and SWLAB_STATE give it a lab of its own name (default
# swlm, 10.77.2, /run/swlm); QUOTA_BACK the seconds lab1 stays at 25% (8; 0: not back);
# QUOTA_VIEWS_CTHEAD (5000) and QUOTA_VIEWS_BONSAI (2000) the quota runs' views (long
# enough that both changes land in the run when `scripts/lab set` takes seconds).
# VIEWS_CTHEAD (24), VIEWS_BONSAI (12), DATA (${SHEARWARP_DATA:-../shared/data}),
# SW_BIN (bin), OUT (build/lab-measure: each run's JSON and stderr).
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$(id -u)" = 0 ] || { echo "lab-measure: needs root (scripts/lab)" >&2; exit 1; }
export SWLAB_PREFIX=${SWLAB_PREFIX:-swlm} SWLAB_NET=${SWLAB_NET:-10.77.2}
export SWLAB_STATE=${SWLAB_STATE:-/run/$SWLAB_PREFIX}
lab=scripts/lab
bin=${SW_BIN:-bin}
data=${DATA:-${SHEARWARP_DATA:-../shared/data}}
out=${OUT:-build/lab-measure}
vc=${VIEWS_CTHEAD:-24}
vb=${VIEWS_BONSAI:-12}
py=/usr/bin/python3
[ -x "$py" ] || py=python3
for f in "$data/cthead.nhdr" "$data/bonsai.nhdr" "$bin/coordinator" "$bin/worker"; do
  [ -e "$f" ] || { echo "lab-measure: no $f" >&2; exit 1; }
done
mkdir -p "$out"
$lab down > /dev/null 2>&1 || true
trap '$lab down > /dev/null 2>&1 || true' EXIT
$lab up --hosts 3 --rate 1gbit --pin > "$out/up.log"
for n in 1 2 3; do
  : > "$out/hosts$n"
  for ((i = 0; i < n; i++)); do echo "lab$i" >> "$out/hosts$n"; done
done

CTHEAD=(--volume "$data/cthead.nhdr" --tf ct-bone --size 256x256 --views "$vc")
LONG=(--volume "$data/cthead.nhdr" --tf ct-bone --size 256x256 --views 3000)
BONSAI=(--volume "$data/bonsai.nhdr" --tf ct-skin --shade --size 1024x1024 --views "$vb")
COMMON=(--threads 1 --no-reference --json --quiet)

want() { [ -z "${ONLY:-}" ] || [[ ",$ONLY," == *",$1,"* ]]; }
rate_all() { local i; for i in 0 1 2; do $lab set "lab$i" --rate "$1" > /dev/null; done; }
cpu_all() { local i=0 p; for p in "$@"; do $lab set "lab$i" --cpu "$p" > /dev/null; i=$((i + 1)); done; }

# Runs a bench on the lab: name, hosts count, then bench arguments.  The
# coordinator's stderr lines get a wall-clock stamp.
bench() {
  local name=$1 n=$2
  shift 2
  { $lab run -- "$bin/coordinator" bench "$@" "${COMMON[@]}" --hosts "$out/hosts$n" 2>&1 1>&3 3>&- |
      while IFS= read -r l; do echo "$(date +%s.%N) $l"; done > "$out/$name.err"; } 3> "$out/$name.jsonl" || true
}

# One JSON line from a run: kind, name, extra JSON fields, [fault time].
emit() {
  "$py" - "$out/$2.jsonl" "$out/$2.err" "$1" "$3" "${4:-}" <<'PY'
import json, sys, statistics as st
path, errp, kind, extra, tfault = sys.argv[1:6]
objs = []
for l in open(path):
    try: objs.append(json.loads(l))
    except ValueError: pass
fr = [o for o in objs if o.get("type") == "frame"]
su = ([o for o in objs if o.get("type") == "summary"] or [{}])[0]
r = {"type": kind}
r.update(json.loads(extra))
r.update({k: su.get(k) for k in ("workers", "join_ms", "ms_min", "ms_median", "ms_max",
          "serial_ms_median", "ratio_median", "imbalance_median", "bytes_to_first",
          "bytes_to_median", "bytes_from_mean", "dropped", "serial_fallback_frames",
          "identical_frames", "first_ms", "reissued")})
# The first frame against the time its bytes take on the link (issue 11: within 2x).
rate = {"1gbit": 1e9, "100mbit": 1e8}.get(r.get("rate") or "1gbit")
if su.get("first_ms") and su.get("bytes_to_first"):
    link_ms = su["bytes_to_first"] * 8 / rate * 1000
    r["first_link_ms"] = round(link_ms, 1)
    r["first_over_link"] = round(su["first_ms"] / link_ms, 2)
r["frames"] = len(fr)
r["drops_in_frames"] = sum(f.get("dropped", 0) for f in fr)
# The summary does not count drops in the warm-up frame; the coordinator's stderr does.
try:
    r["drops_logged"] = sum(1 for l in open(errp) if "dropping worker" in l)
except OSError:
    r["drops_logged"] = None
if kind == "method" and fr:
    names = sorted({w["name"] for f in fr for w in f["workers"]})
    share = {n: [] for n in names}
    for f in fr:
        tot = sum(w["rows"] for w in f["workers"]) or 1
        for w in f["workers"]:
            share[w["name"]].append(w["rows"] / tot)
    r["row_share_median"] = {n: round(st.median(v), 3) for n, v in share.items() if v}
if tfault:
    t0 = float(tfault)
    drops = []
    for l in open(errp):
        ts, _, msg = l.partition(" ")
        if ("dropping worker" in msg or "lost" in msg) and float(ts) >= t0:
            drops.append((round((float(ts) - t0) * 1000), msg.strip()[:160]))
    r["drop_after_fault_ms"] = drops[0][0] if drops else None
    r["drop_reason"] = drops[0][1] if drops else None
    med = su.get("ms_median") or 0
    r["slow_frames"] = sum(1 for f in fr if med and f["ms"] > 3 * med)
print(json.dumps(r))
PY
}

# ---- the links and the logins ----
if want link; then
for rate in 1gbit 100mbit; do
  rate_all "$rate"
  $lab probe lab0 10 | "$py" -c "import json,sys; r=json.load(sys.stdin); r.update(type='link', rate='$rate'); print(json.dumps(r))"
done
rate_all 1gbit
for i in 0 1 2; do
  t0=$(date +%s%N); "$SWLAB_STATE/ssh" "lab$i" true; t1=$(date +%s%N)
  echo "{\"type\":\"login\",\"host\":\"lab$i\",\"ms\":$(( (t1 - t0) / 1000000 ))}"
done
fi

# ---- scenes: 1-3 workstations at 1 Gbit/s and 100 Mbit/s ----
if want scene; then
for rate in 1gbit 100mbit; do
  rate_all "$rate"
  for n in 1 2 3; do
    bench "cthead-$rate-$n" "$n" "${CTHEAD[@]}"
    emit scene "cthead-$rate-$n" "{\"scene\":\"cthead ct-bone 256x256\",\"rate\":\"$rate\",\"hosts\":$n}"
    bench "bonsai-$rate-$n" "$n" "${BONSAI[@]}"
    emit scene "bonsai-$rate-$n" "{\"scene\":\"bonsai ct-skin shaded 1024x1024\",\"rate\":\"$rate\",\"hosts\":$n}"
  done
done
rate_all 1gbit
fi

# ---- weighted against m3 and m4 under CPU quotas ----
if want method; then
# cthead's strips (about 1-2 ms of work) fit inside one quota period, so the
# quotas show on bonsai's (tens of ms) more than on cthead's.
for scene in cthead bonsai; do
  # bonsai: one elevation, so that most frames keep their axis (the 12-view
  # orbit over four elevations changes axis nearly every frame).
  if [ "$scene" = cthead ]; then args=("${CTHEAD[@]}"); else args=("${BONSAI[@]}" --views 36 --elevations 0); fi
  for q in 100,25 100,50,25; do
    IFS=, read -r -a qs <<< "$q"
    cpu_all "${qs[@]}"
    for m in weighted m3 m4; do
      bench "method-$scene-$m-${q//,/-}" "${#qs[@]}" "${args[@]}" --partition "$m"
      emit method "method-$scene-$m-${q//,/-}" "{\"scene\":\"$scene\",\"partition\":\"$m\",\"cpu\":\"$q\",\"hosts\":${#qs[@]}}"
    done
  done
done
cpu_all 100 100 100
fi

# ---- a quota change mid-run ----
wait_worker() {   # namespace index: waits until a worker runs there
  local t
  for ((t = 0; t < 300; t++)); do
    ip netns pids "$SWLAB_PREFIX$1" 2>/dev/null | paste -sd, | xargs -r ps -o comm= -p 2>/dev/null | grep -qx worker && return 0
    sleep 0.1
  done
  return 1
}
worker_pid() {
  local p
  for p in $(ip netns pids "$SWLAB_PREFIX$1" 2>/dev/null); do
    [ "$(ps -o comm= -p "$p" 2>/dev/null)" = worker ] && { echo "$p"; return 0; }
  done
  return 1
}
# ISO-NAME bench-args...: each workstation's sustained rate alone at a
# quota (lab0 at 100%, lab1 at 100% and 25%), on the scene of a quota run,
# as one JSON object {"lab0@100": rate, ...}: the views all three runs
# kept over their ms (a pipelined frame's ms is the time from the previous
# image to its own), in frames per second, leaving out each block's first
# 3 frames (bench alternates blocks of serial and cluster frames; a block's
# first waits for the pipeline to fill) and the first 10 of the run.  Not
# the cost of the frames over their ms: each run is a coordinator of its
# own, with a cost fitted of its own (sw_cost.h), in units of its own; the
# same views are the same work in any.
quota_iso() {
  local name=$1 h q
  shift
  echo "lab1" > "$out/hosts-lab1"
  cp "$out/hosts1" "$out/hosts-lab0"
  for h in lab0@100 lab1@100 lab1@25; do
    q=${h#*@}
    $lab set "${h%@*}" --cpu "$q" > /dev/null
    bench "$name-$h" "-${h%@*}" "$@"
    $lab set "${h%@*}" --cpu 100 > /dev/null
  done
  "$py" - "$out" "$name" <<'PY' | tee -a "$out/quota.jsonl"
import json, sys
out, name = sys.argv[1:3]
r = {"type": "quota_iso", "name": name}
hs = ("lab0@100", "lab1@100", "lab1@25")
kept = {}
for h in hs:
    fr = []
    for l in open(f"{out}/{name}-{h}.jsonl"):
        try:
            o = json.loads(l)
        except ValueError:
            continue
        if o.get("type") == "frame":
            fr.append(o)
    keep, since = {}, 0
    for i, f in enumerate(fr):
        since = 0 if i == 0 or f["t_start_ms"] >= fr[i - 1]["t_end_ms"] else since + 1
        if i >= 10 and since >= 3 and not f.get("serial_fallback"):
            keep[f["view"]] = f["ms"]
    kept[h] = keep
common = set.intersection(*(set(k) for k in kept.values())) if kept else set()
for h in hs:
    m = sum(kept[h][v] for v in common)
    r[h] = round(1000.0 * len(common) / m, 2) if m > 0 else None
    r[h + "_frames"] = len(common)
print(json.dumps(r))
PY
}
# OUT-FILE: until killed, the wall-clock time (unix s) of every change of
# lab1's quota as its cgroup file shows it (polled every 0.5 ms, from the
# lab's high-weight coordinator cgroup, so that the load cannot hold it up
# as it holds up `scripts/lab set`: measured 1.4-4.5 s from the start of the
# command to its return at load 6-10, the write itself early in it).  The
# same mark for any build.
quota_watch() {
  "$py" - "$1" "/sys/fs/cgroup/cpu/${SWLAB_PREFIX}1/cpu.cfs_quota_us" \
      "/sys/fs/cgroup/${SWLAB_PREFIX}1/cpu.max" "/sys/fs/cgroup/cpu/${SWLAB_PREFIX}-coord/tasks" \
      "/sys/fs/cgroup/${SWLAB_PREFIX}-coord/cgroup.procs" <<'PY' > /dev/null 2>&1 &
import os, sys, time
out, files, tasks = sys.argv[1], sys.argv[2:4], sys.argv[4:6]
for t in tasks:
    try:
        with open(t, "w") as f:
            f.write(str(os.getpid()))
        break
    except OSError:
        pass
path = next((f for f in files if os.path.exists(f)), None)
last = None
with open(out, "w") as o:
    while path:
        try:
            with open(path) as f:
                v = f.read().strip()
        except OSError:
            break
        if v != last:
            o.write("%.4f %s\n" % (time.time(), v))
            o.flush()
            last = v
        time.sleep(0.0005)
PY
  echo $!
}
# NAME SCENE-LABEL bench-args...: lab1 goes from 100% to 25% a few seconds
# into the run and back to 100% QUOTA_BACK seconds later (0: not back).
# Each change's wall-clock time, before and after `scripts/lab set`, is
# placed among the frames by their t_start_ms / t_end_ms (the run's clock,
# clock_t0_unix_ms in the summary).
# lab0's and lab1's cgroup cpu.stat throttling counts, "nr_throttled0
# nr_throttled1" (cgroup v1's cpu controller or v2's; "null null" without):
# that a run's quota was in force shows as lab1's count rising by hundreds.
throttled() {
  local i f v out=""
  for i in 0 1; do
    v=null
    for f in "/sys/fs/cgroup/cpu/$SWLAB_PREFIX$i/cpu.stat" "/sys/fs/cgroup/$SWLAB_PREFIX$i/cpu.stat"; do
      [ -r "$f" ] && { v=$(awk '$1 == "nr_throttled" { print $2 }' "$f"); break; }
    done
    out="$out${out:+ }${v:-null}"
  done
  echo "$out"
}
quota_run() {
  local name=$1 label=$2 iso=$3 back=${QUOTA_BACK:-8} thr0 thr1
  shift 3
  thr0=$(throttled)
  bench "$name" 2 "$@" &
  local b=$!
  wait_worker 1 || true; sleep 6   # past the joins and the warm-up frame
  local c1a c1b c2a=0 c2b=0 watch
  watch=$(quota_watch "$out/$name.quota")
  sleep 0.2
  c1a=$(date +%s.%N); $lab set lab1 --cpu 25 > /dev/null; c1b=$(date +%s.%N)
  if [ "$back" != 0 ]; then
    sleep "$back"
    c2a=$(date +%s.%N); $lab set lab1 --cpu 100 > /dev/null; c2b=$(date +%s.%N)
  fi
  wait "$b" || true
  thr1=$(throttled)
  kill "$watch" 2>/dev/null || true
  cpu_all 100 100 100
  "$py" - "$out/$name.jsonl" "$label" "$c1a" "$c1b" "$c2a" "$c2b" "$iso" "$out/$name.quota" "$thr0" "$thr1" <<'PY' | tee -a "$out/quota.jsonl"
import json, sys, statistics as st
objs = []
for l in open(sys.argv[1]):
    try: objs.append(json.loads(l))
    except ValueError: pass
fr = [o for o in objs if o.get("type") == "frame"]
su = ([o for o in objs if o.get("type") == "summary"] or [{}])[0]
label, c1a, c1b, c2a, c2b = sys.argv[2], *map(float, sys.argv[3:7])
iso = json.loads(sys.argv[7]) if len(sys.argv) > 7 and sys.argv[7] else {}
# The quota file's changes (quota_watch): the first line is the value it
# had when the watch started.
watched = []
try:
    watched = [float(l.split()[0]) for l in open(sys.argv[8])][1:]
except (OSError, IndexError, ValueError):
    pass
t0 = su.get("clock_t0_unix_ms")
r = {"type": "quota", "scene": label, "frames": len(fr), "dropped": su.get("dropped"),
     "reissued": su.get("reissued"), "identical_frames": su.get("identical_frames"),
     "ms_median": su.get("ms_median")}
# Each workstation's cgroup nr_throttled before and after the run (throttled).
thr = [x.split() for x in sys.argv[9:11]] if len(sys.argv) > 10 else []
if len(thr) == 2:
    r["nr_throttled"] = {f"lab{i}": [None if thr[0][i] == "null" else int(thr[0][i]),
                                     None if thr[1][i] == "null" else int(thr[1][i])]
                         for i in range(2)}
def wk(f, name):
    return next((w for w in f["workers"] if w["name"] == name), None)
def share(f, name):
    w = wk(f, name)
    return w["planned_share"] if w else 0.0
def sustained(frames, name):
    # The sustained rate: the cost of every strip folded over those frames
    # per ms they took (a sum over a sum, not a median of per-frame rates).
    ws = [wk(f, name) for f in frames]
    c = sum(w["rate_cost"] for w in ws if w)
    m = sum(w["rate_ms"] for w in ws if w)
    return c / m if m > 0 else None
def pct(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p * len(v)))]
names = ["lab0#0", "lab1#0"]
def change(tag, ta, tb, t_next):
    """The frame the change hit: the first whose image came after the cgroup
    write (quota_watch); kept beside it: the first whose record has lab1's
    report of the new quota (frame_by_report, this build's field) and the
    first whose image came after `scripts/lab set` returned (frame_by_command,
    the mark before this round, which can be seconds late).  The new speeds: each worker's rate alone at its new
    quota (quota_iso), and also (fields "_inrun") its sustained rate in this
    run as the speed model measured it, over the frames from 10 after the
    change to the next change (or the end)."""
    tb_ms = tb * 1000 - t0
    ta_ms = ta * 1000 - t0
    k_cmd = next((i for i, f in enumerate(fr) if f["t_end_ms"] > tb_ms), None)
    # The frame the change hit: the first, from the command's start, whose
    # record has lab1's report of the new quota (the quota field, from
    # this round).  `scripts/lab set` can return seconds after its cgroup
    # write (measured 1.4-4.5 s at load 6-10: the shell starved by the
    # lab's high-weight cgroups), hundreds of cthead frames after the change.
    q_new = 0.25 if tag == "to25" else 1.0
    def q_of(f):
        w = wk(f, "lab1#0")
        return w.get("quota") if w else None
    k_rep = next((i for i, f in enumerate(fr) if f["t_end_ms"] > ta_ms and q_of(f) is not None
                  and abs(q_of(f) - q_new) <= 0.01 * q_new), None)
    # The first write the watch saw after the command started: the mark,
    # the same for every build (the reported quota is only in this one's).
    tw = next((t for t in watched if t >= ta - 0.05), None)
    k_w = None if tw is None else next((i for i, f in enumerate(fr)
                                        if f["t_end_ms"] > tw * 1000 - t0), None)
    k0 = k_w if k_w is not None else k_rep if k_rep is not None else k_cmd
    if k0 is None:
        return
    k1 = next((i for i, f in enumerate(fr) if t_next and f["t_start_ms"] > t_next * 1000 - t0), len(fr))
    after = fr[k0 + 10:k1]
    c = {"frame": k0, "frame_by_command": k_cmd, "frame_by_report": k_rep,
         "write_after_start_ms": None if tw is None else round((tw - ta) * 1000, 1),
         "t_ms": round(tb_ms, 1),
         "command_ms": round((tb - ta) * 1000, 1),
         "frames_in_window": len(after)}
    v = {n: sustained(after, n) for n in names}
    if len(after) < 10 or not all(v.values()):
        r[tag] = c
        return
    tot = sum(v.values())
    q1 = "lab1@25" if tag == "to25" else "lab1@100"
    iv = {"lab0#0": iso.get("lab0@100"), "lab1#0": iso.get(q1)}
    itot = sum(iv.values()) if all(iv.values()) else None
    before = fr[max(0, k0 - 30):k0]
    for n in names:
        sh = [share(f, n) for f in fr[:k1]]
        a = sh[k0 + 10:k1]
        def until(target, tol):
            # The first frame from which the share stays within tol for 5 frames.
            ok = [abs(x - target) <= tol * target for x in sh]
            k = next((i for i in range(k0, k1 - 4) if all(ok[i:i + 5])), None)
            return None if k is None else k - k0
        def until_local(tol, span=30):
            # The same against the speeds around each frame: lab1's sustained
            # rate over the two's in frames [i, i + span) (at this machine's
            # load the other worker's own rate drifts 40% within a phase, so
            # the phase's mean is no target for the frames right after).
            def tgt(i):
                u = {m: sustained(fr[i:min(i + span, k1)], m) for m in names}
                return u[n] / sum(u.values()) if all(u.values()) else None
            ok = []
            for i in range(k0, k1 - span):
                t = tgt(i)
                ok.append(t is not None and abs(sh[i] - t) <= tol * t)
            k = next((i for i in range(len(ok) - 4) if all(ok[i:i + 5])), None)
            return k
        def within(target):
            return round(sum(abs(x - target) <= 0.1 * target for x in a) / len(a), 3)
        inrun = v[n] / tot
        target = iv[n] / itot if itot else inrun
        c[n] = {"new_speed": round(iv[n], 1) if itot else None, "target_share": round(target, 4),
                "share_before": round(st.median(share(f, n) for f in before), 4) if before else None,
                "frames_until_within_10pct": until(target, 0.1),
                "frames_until_within_20pct": until(target, 0.2),
                "within_10pct_after": within(target),
                "share_after_p10_p50_p90": [round(pct(a, q), 4) for q in (0.1, 0.5, 0.9)],
                "share_step_mean": round(st.mean(abs(a[i + 1] - a[i]) for i in range(len(a) - 1)), 4),
                "new_speed_inrun": round(v[n], 1), "target_share_inrun": round(inrun, 4),
                "frames_until_within_10pct_inrun": until(inrun, 0.1),
                "frames_until_within_10pct_local": until_local(0.1),
                "within_10pct_after_inrun": within(inrun)}
    c["ms_median_before"] = st.median(f["ms"] for f in before) if before else None
    c["ms_median_after"] = st.median(f["ms"] for f in after)
    r[tag] = c
if t0:
    change("to25", c1a, c1b, c2a if c2a > 0 else None)
    if c2a > 0:
        change("to100", c2a, c2b, None)
print(json.dumps(r))
PY

}
# The medians over the runs of each scene and change (lab1's share).
quota_summary() {
  "$py" - "$out/quota.jsonl" <<'PY'
import json, sys, statistics as st
runs = [r for r in map(json.loads, open(sys.argv[1])) if r.get("type") == "quota"]
for scene in sorted({r["scene"] for r in runs}):
    for tag in ("to25", "to100"):
        cs = [r[tag]["lab1#0"] for r in runs if r["scene"] == scene and "lab1#0" in r.get(tag, {})]
        if not cs:
            continue
        def med(k):
            # "never" counts as the largest; of an even count, the upper middle.
            v = [c.get(k) if c.get(k) is not None else 10**6 for c in cs]
            m = st.median_high(v)
            return None if m >= 10**6 else m
        print(json.dumps({"type": "quota_median", "scene": scene, "change": tag, "runs": len(cs),
                          "frames_until_within_10pct": med("frames_until_within_10pct"),
                          "frames_until_within_20pct": med("frames_until_within_20pct"),
                          "within_10pct_after": med("within_10pct_after"),
                          "share_step_mean": med("share_step_mean"),
                          "target_share": med("target_share"),
                          "frames_until_within_10pct_inrun": med("frames_until_within_10pct_inrun"),
                          "target_share_inrun": med("target_share_inrun")}))
PY
}
if want quota; then
: > "$out/quota.jsonl"
for ((run = 1; run <= ${RUNS:-3}; run++)); do
QC=(--volume "$data/cthead.nhdr" --tf ct-bone --size 256x256)
QB=(--volume "$data/bonsai.nhdr" --tf ct-skin --shade --size 1024x1024 --elevations 0)
iso=$(quota_iso "quota-iso-cthead-$run" "${QC[@]}" --views 600 | tail -1)
quota_run "quota-cthead-$run" "cthead ct-bone 256x256" "$iso" "${QC[@]}" --views "${QUOTA_VIEWS_CTHEAD:-5000}"
iso=$(quota_iso "quota-iso-bonsai-$run" "${QB[@]}" --views 100 | tail -1)
quota_run "quota-bonsai-$run" "bonsai ct-skin shaded 1024x1024" "$iso" "${QB[@]}" --views "${QUOTA_VIEWS_BONSAI:-2000}"
done
quota_summary
fi

# ---- faults: a link cut and a SIGKILL, 3 workstations ----
if want fault; then
bench partition 3 "${LONG[@]}" &
b=$!
wait_worker 1 || true; sleep 6   # past the joins and the warm-up frame; the run lasts ~30 s
t=$(date +%s.%N)
$lab set lab1 --link down > /dev/null
sleep 5
alive=false; worker_pid 1 > /dev/null && alive=true
$lab set lab1 --link up > /dev/null
wait "$b" || true
emit fault partition "{\"fault\":\"ip link set DEV down on lab1 for 5 s\",\"worker_alive_after_5s\":$alive}" "$t"

bench kill 3 "${LONG[@]}" &
b=$!
wait_worker 1 || true; sleep 6
t=$(date +%s.%N)
kill -KILL "$(worker_pid 1)" 2>/dev/null || true
wait "$b" || true
emit fault kill "{\"fault\":\"SIGKILL of lab1's worker\"}" "$t"
fi
