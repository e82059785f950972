#!/usr/bin/env python3
"""scripts/paper/model.py DATA [FIGS]: the paper's experiments from measure's tables.

Reads DATA/frames.tsv, workers.tsv (measured, every engine timed alone)
and their repeats, repeat-*.tsv, repeat2-*.tsv, ... (run.sh's REPEAT=N):
the model is fitted and checked on each frame's median measurement
(measurements.py), the tables and figures are of it; plan-frames.tsv, plan-workers.tsv (the partitions alone, up to p = 256),
formulas.tsv and beyond-*.tsv (each plain or .gz), and writes on stdout the
Markdown results that the README quotes (docs/paper/results.md), plus the
tables the plots read (FIGS/fig-*.dat, FIGS defaulting to DATA).

1. Frame times on a network.  A frame on p machines is
       plan + max_k (worker k: decode, render, encode; m1: its swap rounds
                     and their links) + coordinator link + merge + warp,
   with the coordinator's link carrying every byte to and from the workers
   in turn (one NIC): bytes * beta + messages * alpha.  Measured times are
   the engines' own, the link is this formula: nothing on this machine is a
   network (README says so).
2. The cost model, fitted on p <= 3 (least squares, per dataset and method
   family: sheared m3/m4/weighted, m1, m2):
       render_k  = a * cost_k + b * scanlines_k + c     (cost: RLE samples)
       wcpu_k    = e * bytes_k + f                      (decode + encode)
       merge     = mu * bytes_from + nu * p + kappa
       swap_k    = s * peer_bytes_k + t * peer_msgs_k
       plan      = pi0[method] + pi1 * p + pi2 * rows_resent,  warp = its median
       bytes     = per scanline and per worker, fitted the same way
   and, for the methods that weigh the workers by measured speed (m1, m2,
   weighted), the rows a moving partition sends again: per worker, drawn
   from what one worker was sent at p = 2, 3 (per boundary it shares),
   on the coordinator's link, in its plan and in the worker's time
   (inflating them: per byte received).  Their medians over the orbit
   are averaged over DRAWS draws of a whole orbit.
   It predicts p = 4, 6, 8 from the partitions alone (plan-*.tsv: each
   worker's cost and scanlines, exactly as the engine plans them) and is
   compared with the measured frames; then p = 16 .. 256.
"""
import math
import os
import random
import statistics
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fit import nnls, robust  # noqa: E402
import slabs  # noqa: E402
import measurements  # noqa: E402
from repeat_report import repeat_section  # noqa: E402
from formulas_report import formulas_section  # noqa: E402

OUT = sys.argv[1] if len(sys.argv) > 1 else "build/paper"
FIGS = sys.argv[2] if len(sys.argv) > 2 else OUT
DATASETS = ["brain-small", "brain-big", "head-small", "head-middle", "head-big", "engine"]
METHODS = ["m1", "m2", "m3", "m4", "weighted"]
MEASURED_P = [1, 2, 3, 4, 6, 8]
FIT_P = [1, 2, 3]
CHECK_P = [4, 6, 8]
BIG_P = [1, 2, 3, 4, 6, 8, 16, 32, 64, 128, 256]

# Links: (beta ms per byte, alpha ms per message, name, source)
LINKS = {
    "1g": (8e-6, 0.050, "1 Gbit/s Ethernet (125 MB/s, 50 us a message)"),
    "10g": (0.8e-6, 0.020, "10 Gbit/s Ethernet (1.25 GB/s, 20 us a message)"),
    "sp2": (1.0 / 40e3, 0.040, "IBM SP2 High Performance Switch under MPL (40 MB/s, 40 us)"),
}
LAB = "1g"
# Draws of the rows a moving partition sends again (Model.predict).
DRAWS = 64
# The methods whose partition weighs the workers by their measured speeds
# (cengine.c, cengine_swap.c); m3 and m4 do not.
SPEED_WEIGHTED = ("m1", "m2", "weighted")


def family(m):
    return m if m in ("m1", "m2") else "sheared"


def read(path, cols):
    """A measure table, plain or gzip (the copy kept in docs/paper/data)."""
    rows = []
    if not os.path.exists(path) and os.path.exists(path + ".gz"):
        import gzip
        opener = lambda: gzip.open(path + ".gz", "rt")
    else:
        opener = lambda: open(path)
    with opener() as f:
        for ln, line in enumerate(f, 1):
            if not line.strip() or line.startswith("#"):
                continue
            v = line.rstrip("\n").split("\t")
            try:
                r = {c: (v[i] if c in ("name", "method") else float(v[i]))
                     for i, c in enumerate(cols) if i < len(v)}
            except ValueError as e:
                sys.exit("%s:%d: %s" % (path, ln, e))
            if "cost" in cols and "own" in cols:
                if "own" not in r:
                    if r["method"] == "m2":
                        sys.exit("%s:%d: an m2 row without its own samples (measured before "
                                 "measure.c wrote them: measure m2 again)" % (path, ln))
                    r["own"] = r["cost"]
            rows.append(r)
    return rows


FCOLS = ["name", "method", "p", "view", "axis", "iw", "ih", "swapped", "plan", "merge", "warp",
         "serial", "identical", "maxdiff"]
# own: the RLE samples of the worker's own part of the volume (m2: its
# cell rows over every layer; in tables measured before issue 16's engine
# fix, cost is its strip's scanline cost, which also counts the rows of the
# others projecting there, and since then the same as own); done: the samples it
# reported compositing.  Tables measured before these columns lack them
# (own is then the cost, which it is for every method but m2).
WCOLS = ["name", "method", "p", "view", "axis", "k", "cost", "rows", "swapped", "handle",
         "render", "swap", "bto", "bfrom", "bpeer", "mto", "mfrom", "mpeer", "own", "done"]
PFCOLS = ["name", "method", "p", "view", "axis", "iw", "ih", "swapped"]
PWCOLS = ["name", "method", "p", "view", "axis", "k", "cost", "rows", "swapped", "own"]

os.makedirs(FIGS, exist_ok=True)
pframes = read(os.path.join(OUT, "plan-frames.tsv"), PFCOLS)
pworkers = read(os.path.join(OUT, "plan-workers.tsv"), PWCOLS)

def by_frame(rows, many):
    """Rows keyed by (dataset, method, p, view): one row, or a list of them."""
    out = defaultdict(list) if many else {}
    for r in rows:
        key = (r["name"], r["method"], int(r["p"]), int(r["view"]))
        if many:
            out[key].append(r)
        else:
            out[key] = r
    return out


# Every measurement of the study (measurements.py: frames/workers, then
# run.sh's repeats), each (label, frames by key, workers by key).  Head
# (big) beyond the validation range (run.sh), measured once, is the first's.
SETS = []
for label, ftab, wtab in measurements.names(OUT):
    frames, workers = read(os.path.join(OUT, ftab), FCOLS), read(os.path.join(OUT, wtab), WCOLS)
    if label == "first" and (os.path.exists(os.path.join(OUT, "beyond-frames.tsv")) or
                             os.path.exists(os.path.join(OUT, "beyond-frames.tsv.gz"))):
        frames += read(os.path.join(OUT, "beyond-frames.tsv"), FCOLS)
        workers += read(os.path.join(OUT, "beyond-workers.tsv"), WCOLS)
    SETS.append((label, by_frame(frames, False), by_frame(workers, True)))
PF, PW = by_frame(pframes, False), by_frame(pworkers, True)


def med(xs):
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return statistics.median(xs) if xs else float("nan")


# ---- 1. Measured frames on a link ----

def measured(key, link=LAB, tables=None):
    """Components of one measured frame on a link: (sw, comp, comm, total,
    bytes); tables: (frames, workers) by frame, F and W unless given."""
    beta, alpha, _ = LINKS[link]
    Fd, Wd = tables or (F, W)
    f, ws = Fd[key], Wd[key]
    # Worker k's critical path: decode + render + encode, then its swap
    # rounds with their links (a switch: the workers' links are their own).
    paths, renders, cpus = [], [], []
    for w in ws:
        cpu = max(w["handle"] - w["render"], 0.0)
        peer = w["bpeer"] * beta + w["mpeer"] * alpha
        paths.append(w["handle"] + w["swap"] + peer)
        renders.append(w["render"])
        cpus.append(cpu + peer)
    link_coord = sum(w["bto"] + w["bfrom"] for w in ws) * beta + \
        sum(w["mto"] + w["mfrom"] for w in ws) * alpha
    sw = max(renders) + f["warp"]
    comp = f["merge"] + max(w["swap"] for w in ws)
    comm = link_coord + max(cpus)
    total = f["plan"] + max(paths) + link_coord + f["merge"] + f["warp"]
    nbytes = sum(w["bto"] + w["bfrom"] + w["bpeer"] for w in ws)
    return dict(sw=sw, comp=comp, comm=comm, total=total, bytes=nbytes, plan=f["plan"])


def measured_median(name, method, p, link=LAB, tables=None):
    Fd = (tables or (F, W))[0]
    comps = [measured((name, method, p, v), link, tables) for v in VIEWS if (name, method, p, v) in Fd]
    if not comps:
        return None
    return {k: med([c[k] for c in comps]) for k in comps[0]}


# What the model is fitted and checked on: each frame's median measurement
# (measurements.py), whole; SRC[key] says which one it is.
F, W, SRC = measurements.median_frames([(f, w) for _, f, w in SETS],
                                       lambda key, Fd, Wd: measured(key, LAB, (Fd, Wd))["total"])
BEYOND_P = sorted({k[2] for k in F} - set(MEASURED_P))
VIEWS = sorted({k[3] for k in F})
# Only datasets measured with every method (a run in progress has the others).
DATASETS = [n for n in DATASETS if all(any(k[0] == n and k[1] == m for k in F) for m in METHODS)]


# ---- 2. The cost model ----

def median_rows(Wd, name, methods, ps):
    """Per (method, p, view): the median run is already chosen by measure
    (and the median measurement by measurements.py); here every worker row
    of those frames."""
    out = []
    for (n, m, p, v), ws in Wd.items():
        if n == name and m in methods and p in ps:
            out.extend(ws)
    return out


def recv_pixels(fam, p, iw, ih, swapped, rows):
    """Pixels the coordinator takes in: every strip's for the sheared methods
    and m2 (whose strips overlap), p whole partials for m1 without the swap,
    the image once after it."""
    if fam == "m1":
        return iw * ih if (swapped and p > 1) or p == 1 else p * iw * ih
    return iw * sum(rows)


class Model:
    def __init__(self, name, fam, fit_p, tables=None):
        """Fitted on the frames of tables, (frames, workers) by frame: the
        median measurements (F, W) unless given (one measurement alone, to
        compare)."""
        self.name, self.fam = name, fam
        self.F, self.W = tables or (F, W)
        methods = [m for m in METHODS if family(m) == fam]
        ws = median_rows(self.W, name, methods, fit_p)
        fr = [self.F[k] for k in self.F if k[0] == name and k[1] in methods and k[2] in fit_p]
        # Render: a robust fit (the machine is shared: drop the worst 10%
        # of residuals and refit once), per sample of the worker's own part
        # of the volume.  (m2's strip cost, before issue 16 the scanlines'
        # samples, counts the other workers' rows that project there too: at p <= 3 it is
        # nearly the whole volume's for every worker, and the fit gave it
        # no weight on three datasets.)
        fkey = lambda w: (name, w["method"], int(w["p"]), int(w["view"]))
        # m1's worker (slabs.py): measure's render column splits its FRAME's
        # handling one way when it swaps and another when not, so it is
        # fitted whole (fit_partial).  m2 always sends a partial: its split
        # is the same at every p, and fitted as it is.
        if fam != "m1":
            X = [[w["own"], w["rows"], 1.0] for w in ws if w["own"] > 0]
            y = [w["render"] for w in ws if w["own"] > 0]
            self.r = robust(nnls, X, y)
            # Worker CPU on the messages: per byte received (encoding rows
            # inflated and stored), per byte sent (its strips deflated), fixed.
            X = [[w["bto"] + w["bfrom"], 1.0] for w in ws]
            y = [max(w["handle"] - w["render"], 0.0) for w in ws]
            self.c = robust(nnls, X, y)
        if fam in ("m1", "m2"):
            self.fit_partial(ws)
        # Rows inflated and stored, apart from the strips deflated: per
        # byte received (what rows sent again cost the worker).  The same
        # code for every method, so fitted where the workers' time is
        # cleanest and rows were sent again most, the sheared methods' frames.
        sh = median_rows(self.W, name, [m for m in METHODS if family(m) == "sheared"], fit_p)
        self.c_rows = robust(nnls, [[w["bto"], w["bfrom"], 1.0] for w in sh],
                             [max(w["handle"] - w["render"], 0.0) for w in sh])[0]
        # Bytes: to a worker (per worker), from it (per scanline x width for
        # sheared and m2; per image for m1).
        self.bto = med([w["bto"] for w in ws])
        self.mto = med([w["mto"] for w in ws])
        # Rows sent again (churn), per method: a partition that moves from
        # frame to frame (weighted's, whose speeds are re-estimated every
        # frame) sends a worker the rows of the scanlines it gained and did
        # not hold.  Each boundary between two workers moves on its own, so
        # the traffic is fitted per boundary and per frame (the mean over
        # the frames with p = 2, 3), with the distribution of what one
        # worker receives, for the busiest one (churn_max).
        self.churn = {}
        for m in methods:
            if m not in SPEED_WEIGHTED:
                self.churn[m] = (0.0, [])
                continue
            fm = [k for k in self.W if k[0] == name and k[1] == m and k[2] in fit_p and k[2] > 1]
            nb = sum(k[2] - 1 for k in fm)
            per = [(self.extra(w) * k[2] / (k[2] - 1), max(w["mto"] - self.mto, 0.0))
                   for k in fm for w in self.W[k]]
            mean = sum(self.extra(w) for k in fm for w in self.W[k]) / nb if nb else 0.0
            self.churn[m] = (mean, per)
        if fam == "sheared":   # m1's and m2's bytes: fit_partial
            self.bpx = med([w["bfrom"] / (w["rows"] * self.F[fkey(w)]["iw"]) for w in ws if w["rows"] > 0])
        # Swap rounds (m1 with p a power of two): per peer byte and message,
        # the per-message cost only where more than one round was measured
        # (at p = 2 every worker has one message: a per-message cost there
        # is an intercept, which log2(p) rounds would multiply).
        sw = [w for w in ws if w["mpeer"] > 0]
        if sw and len({w["mpeer"] for w in sw}) > 1:
            self.s = robust(nnls, [[w["bpeer"], w["mpeer"]] for w in sw], [w["swap"] for w in sw])
        elif sw:
            self.s = [robust(nnls, [[w["bpeer"]] for w in sw], [w["swap"] for w in sw])[0], 0.0]
        else:
            self.s = [0.0, 0.0]
        # Merge at the coordinator: per pixel received (copied, or put
        # "over" the image for m1 without the swap and m2), per STRIP.
        X, y = [], []
        for f in fr:
            key = (name, f["method"], int(f["p"]), int(f["view"]))
            X.append([recv_pixels(fam, f["p"], f["iw"], f["ih"], f["swapped"],
                                  [w["rows"] for w in self.W[key]]),
                      sum(w["mfrom"] for w in self.W[key]), 1.0])
            y.append(f["merge"])
        self.m = robust(nnls, X, y)
        # Planning: a line in p through the medians of each (method, p), by
        # Theil-Sen (the median of the pairwise slopes), which one noisy
        # p cannot tilt the way least squares lets it.
        # The rows it sends cost the plan too (copied into the ROWS
        # messages): per byte, fitted within each (method, p), and taken
        # out before the line is drawn.
        groups = sorted({(f["method"], int(f["p"])) for f in fr})
        X, y = [], []
        for f in fr:
            key = (name, f["method"], int(f["p"]), int(f["view"]))
            g = (f["method"], int(f["p"]))
            X.append([self.resent(self.W[key])] + [1.0 if g == h else 0.0 for h in groups])
            y.append(f["plan"])
        self.plan_b = robust(nnls, X, y)[0]
        pts = defaultdict(list)
        for f in fr:
            key = (name, f["method"], int(f["p"]), int(f["view"]))
            pts[(f["method"], int(f["p"]))].append(f["plan"] - self.plan_b * self.resent(self.W[key]))
        # One slope (pairs within a method), an intercept per method: m4
        # computes footprint areas that the others do not.
        xy = {m: [(k[1], med(v)) for k, v in pts.items() if k[0] == m] for m in methods}
        slopes = [(y2 - y1) / (x2 - x1) for ps in xy.values() for i, (x1, y1) in enumerate(ps)
                  for (x2, y2) in ps[i + 1:] if x2 != x1]
        slope = max(med(slopes), 0.0) if slopes else 0.0
        self.plans = {m: [slope, max(med([y - slope * x for x, y in ps]), 0.0)]
                      for m, ps in xy.items() if ps}
        self.plan = [slope, med([v[1] for v in self.plans.values()])]
        if fam == "sheared":   # it warps each strip as it comes: what is left
            self.warp = [0.0, med([f["warp"] for f in fr])]
        else:                  # the partials put "over" in the finish, then the warp
            self.warp = robust(nnls, [[self.over(f), 1.0] for f in fr], [f["warp"] for f in fr])

    def over(self, f):
        """Pixels put "over" in the finish of measured frame f (slabs.py)."""
        ws = self.W[(self.name, f["method"], int(f["p"]), int(f["view"]))]
        return slabs.over_pixels(self.fam, f["p"], f["iw"], f["ih"], f["swapped"], [w["rows"] for w in ws])

    def extra(self, w):
        """The bytes of rows a measured worker was sent again: its messages
        beyond the FRAME every worker gets (whose size varies with p: m1
        lists the swap's ranks), in the ROWS messages they came in."""
        return max(w["bto"] - self.bto, 0.0) if w["mto"] > self.mto else 0.0

    def resent(self, ws):
        """The bytes of rows a measured frame sent again (the plan copies them)."""
        return sum(self.extra(w) for w in ws)

    def fit_partial(self, ws):
        """m1's and m2's partials (slabs.py): their bytes as a power of the
        share of the volume; m1's worker: the FRAME's handling whole, per
        sample of its slab, per scanline of the image (it composites them
        all), fixed, and per byte it deflates there."""
        fw = lambda w: self.F[(self.name, self.fam, int(w["p"]), int(w["view"]))]
        tot = defaultdict(float)
        for w in ws:
            tot[(int(w["p"]), int(w["view"]))] += w["own"]
        share = lambda w: w["own"] / tot[(int(w["p"]), int(w["view"]))] if w["own"] > 0 else 0.0
        full = {int(w["view"]): w["bfrom"] for w in ws if int(w["p"]) == 1}
        frames = defaultdict(list)
        for w in ws:
            frames[(int(w["p"]), int(w["view"]))].append((share(w), w["bfrom"], w["bpeer"]))
        self.kappa = med(slabs.frame_kappas(
            [(p, self.F[(self.name, self.fam, p, v)]["swapped"], full.get(v, 0.0), x) for (p, v), x in frames.items()]))
        self.kappa = 0.0 if math.isnan(self.kappa) else self.kappa
        # rho: the whole image's bytes a pixel (p = 1; m1 also every region
        # after the swap, all of its slabs composited).
        self.bpx = med([w["bfrom"] / (fw(w)["iw"] * fw(w)["ih"] / w["p"]) for w in ws if w["bfrom"] > 0 and
                        (w["p"] == 1 or (self.fam == "m1" and fw(w)["swapped"]))])
        self.enc = 0.0
        if self.fam != "m1":
            return
        X = [[w["own"], fw(w)["ih"], 1.0, slabs.frame_send(w["p"], fw(w)["swapped"], w["bfrom"], w["bpeer"],
                                                            share(w), self.kappa)]
             for w in ws if w["own"] > 0]
        c = robust(nnls, X, [w["handle"] for w in ws if w["own"] > 0])
        self.r, self.enc, self.c = c[:3], c[3], [0.0, 0.0]

    def render(self, cost, rows):
        return max(self.r[0] * cost + self.r[1] * rows + self.r[2], 0.0) if cost > 0 else 0.0

    def predict(self, method, p, view, link=LAB, cpu=1.0):
        """Predicted components of one frame from the partition alone: one
        dict, or DRAWS of them when the method sends rows again (each a
        draw of what every worker is sent again, below)."""
        beta, alpha, _ = LINKS[link]
        pf, pws = PF.get((self.name, method, p, view)), PW.get((self.name, method, p, view))
        if pf is None:
            return None
        wi, hi, swp = pf["iw"], pf["ih"], pf["swapped"]
        rests, renders, cpus, swaps = [], [], [], []
        btot = mtot = 0.0
        tot = sum(w["own"] for w in pws)
        for w in pws:
            bto = self.bto
            if self.fam in ("m1", "m2"):
                # Its part over every scanline it reaches (m1: all); its
                # bytes from its share of the volume (slabs.py).
                rend = self.render(w["own"], hi if self.fam == "m1" else w["rows"]) * cpu
                bfrom, bpeer, enc = slabs.worker_bytes(self.bpx, self.kappa, p, wi, hi, swp,
                                                       w["own"] / tot if tot > 0 else 0.0)
                mpeer = slabs.rounds(p) if swp else 0
                wcpu = (self.enc * enc if self.fam == "m1" else
                        max(self.c[0] * (bto + bfrom) + self.c[1], 0.0)) * cpu
            else:
                rend = self.render(w["own"], w["rows"]) * cpu
                bfrom, bpeer, mpeer = self.bpx * w["rows"] * wi, 0.0, 0.0
                wcpu = max(self.c[0] * (bto + bfrom) + self.c[1], 0.0) * cpu
            busy = w["cost"] > 0 or w["rows"] > 0
            mfrom = (1.0 if busy else 0.0)
            swap = max(self.s[0] * bpeer + self.s[1] * mpeer, 0.0) * cpu
            peer = bpeer * beta + mpeer * alpha
            rests.append(wcpu + swap + peer)
            renders.append(rend)
            cpus.append(wcpu + peer)
            swaps.append(swap)
            btot += bto + bfrom
            mtot += self.mto + mfrom
        px = recv_pixels(self.fam, p, wi, hi, swp, [w["rows"] for w in pws])
        nstrips = sum(1 for w in pws if w["cost"] > 0 or w["rows"] > 0)
        merge = max(self.m[0] * px + self.m[1] * nstrips + self.m[2], 0.0) * cpu
        pm = self.plans.get(method, self.plan)
        plan = max(pm[0] * p + pm[1], 0.0) * cpu
        warp = max(self.warp[0] * slabs.over_pixels(self.fam, p, wi, hi, swp, [w["rows"] for w in pws]) +
                   self.warp[1], 0.0) * cpu

        def frame(drawn):
            """The frame with drawn[k] = (bytes, messages) of the rows sent
            again to worker k: on the coordinator's link, in its plan
            (copied into the messages) and in the worker's time (inflated)."""
            rb = sum(x[0] for x in drawn)
            link_coord = (btot + rb) * beta + (mtot + sum(x[1] for x in drawn)) * alpha
            extra = [self.c_rows * x[0] * cpu for x in drawn]
            path = max(r + a + b for r, a, b in zip(renders, rests, extra))
            pl = plan + self.plan_b * rb * cpu
            wc = max(a + b for a, b in zip(cpus, extra))
            return dict(sw=max(renders) + warp, comp=merge + max(swaps), comm=link_coord + wc,
                        total=pl + path + link_coord + merge + warp, plan=pl, link=link_coord,
                        merge=merge, warp=warp, maxrender=max(renders),
                        meanrender=sum(renders) / len(renders), swap=max(swaps), wcomm=wc,
                        resent=rb)

        per = self.churn.get(method, (0.0, []))[1]
        if p < 2 or not per:
            return frame([(0.0, 0.0)] * p)
        # A method that weighs by measured speed: what each worker is sent
        # again, drawn from what one worker of a frame at p <= 3 was (the
        # bytes per boundary it shares, scaled to its share of p - 1), with
        # a seed of the frame's own: the same numbers every run.
        rng = random.Random("%s %s %d %d" % (self.name, method, p, view))
        scale = (p - 1) / p
        return [frame([(x[0] * scale, x[1]) for x in (rng.choice(per) for _ in range(p))])
                for _ in range(DRAWS)]

    def predict_median(self, method, p, link=LAB, cpu=1.0):
        """The median over the orbit, as measured: with rows sent again,
        the mean over the draws of the orbit's median (each draw one frame
        a view, as a measured orbit is)."""
        comps = [self.predict(method, p, v, link, cpu) for v in VIEWS]
        comps = [c for c in comps if c]
        if not comps:
            return None
        if isinstance(comps[0], dict):
            return {k: med([c[k] for c in comps]) for k in comps[0]}
        keys = comps[0][0].keys()
        return {k: statistics.mean(med([c[d][k] for c in comps]) for d in range(DRAWS)) for k in keys}


# Two fits: on p <= 3, to be checked on p = 4, 6, 8 (the validation); and on
# every p measured (<= 8), for the extrapolation, checked in turn against
# head (big) measured at 16, 32, 64.
models, models8 = {}, {}
for n in DATASETS:
    for fam in ("sheared", "m1", "m2"):
        models[(n, fam)] = Model(n, fam, FIT_P)
        models8[(n, fam)] = Model(n, fam, MEASURED_P)


def model_for(n, m):
    return models[(n, family(m))]


def model8_for(n, m):
    return models8[(n, family(m))]


def models_on(tables):
    """model_for of the fit on p <= 3 of one measurement alone (tables:
    its frames and workers by frame), to compare with the median's."""
    ms = {(n, fam): Model(n, fam, FIT_P, tables) for n in DATASETS for fam in ("sheared", "m1", "m2")}
    return lambda n, m: ms[(n, family(m))]


def pct(a, b):
    return 100.0 * (a - b) / b


PARTS = {"maxrender": "the busiest worker's render (load balance)",
         "link": "the coordinator's link", "merge": "the coordinator's merge",
         "plan": "the coordinator's planning (per worker, and copying the rows it sends again)",
         "swap": "the swap rounds",
         "wcomm": "the workers' message handling"}


def stops_because(best, last):
    """The part that grows most from the best p to p = 256."""
    growth = {k: last[k] - best[k] for k in PARTS}
    k = max(growth, key=growth.get)
    imb = last["maxrender"] / last["meanrender"] if last["meanrender"] > 0 else float("nan")
    return "%s: +%.1f ms to p=256 (render imbalance there %.1f)" % (PARTS[k], growth[k], imb)


# ---- Output ----

P = print
P("<!-- generated by scripts/paper/model.py from build/paper/*.tsv; do not edit -->")
mach = open(os.path.join(OUT, "machine.txt")).read().strip().splitlines() \
    if os.path.exists(os.path.join(OUT, "machine.txt")) else []
P("## Measured (each engine alone, one thread; link: %s)\n" % LINKS[LAB][2])
for line in mach:
    P("    " + line.lstrip("# "))
P("")

# Serial baseline and identity.
P("| dataset | voxels | serial ms (1 thread, median) | frames identical (m3/m4/weighted) | m1/m2 largest difference |")
P("|---|---|---|---|---|")
for n in DATASETS:
    fr = [F[k] for k in F if k[0] == n]
    if not fr:
        continue
    ser = med([f["serial"] for f in fr if f["method"] == "m4" and f["p"] == 1])
    sh = [f for f in fr if family(f["method"]) == "sheared"]
    ident = sum(int(f["identical"]) for f in sh)
    md = max(f["maxdiff"] for f in fr if family(f["method"]) != "sheared")
    vox = {"brain-small": "128x128x84", "brain-big": "128x128x109", "head-small": "128x128x113",
           "head-middle": "256x256x113", "head-big": "256x256x225", "engine": "256x256x110"}[n]
    P("| %s | %s | %.2f | %d of %d | %.3g |" % (n, vox, ser, ident, len(sh), md))
P("")

# Figure 7 (head big) and 8 (every dataset): the medians.
fig = open(os.path.join(FIGS, "fig-measured.dat"), "w")
fig.write("# dataset method p sw comp comm total bytes\n")
P("### Total frame time, ms (median over the orbit), 1 Gbit/s\n")
P("| dataset | method | " + " | ".join("p=%d" % p for p in MEASURED_P) + " |")
P("|---|---|" + "---|" * len(MEASURED_P))
best = {}
for n in DATASETS:
    for m in METHODS:
        cells = []
        for p in MEASURED_P + (BEYOND_P if n == "head-big" else []):
            c = measured_median(n, m, p)
            if c is None:
                cells.append("-")
                continue
            fig.write("%s %s %d %.4f %.4f %.4f %.4f %.0f\n" % (n, m, p, c["sw"], c["comp"], c["comm"],
                                                           c["total"], c["bytes"]))
            if p not in MEASURED_P:
                continue   # in the figure only; its table is below
            cells.append("%.2f" % c["total"])
            best.setdefault((n, p), []).append((c["total"], m))
        P("| %s | %s | %s |" % (n, m, " | ".join(cells)))
fig.close()
P("")
P("### Head (big): shear-warp, compositing and communication, ms (Figure 7)\n")
P("| method | part | " + " | ".join("p=%d" % p for p in MEASURED_P) + " |")
P("|---|---|" + "---|" * len(MEASURED_P))
for m in METHODS:
    for part, label in (("sw", "shear-warp"), ("comp", "compositing"), ("comm", "communication"),
                        ("bytes", "KiB per frame")):
        cells = []
        for p in MEASURED_P:
            c = measured_median("head-big", m, p)
            if c is None:
                cells.append("-")
            else:
                cells.append("%.1f" % (c[part] / 1024) if part == "bytes" else "%.2f" % c[part])
        P("| %s | %s | %s |" % (m, label, " | ".join(cells)))
P("")

# Where a sheared frame's time goes.
P("### Head (big), m4: where the time goes (measured medians, ms, 1 Gbit/s)\n")
P("| p | coordinator plan | slowest worker's render | its messages | coordinator link | merge | warp | total |")
P("|---|---|---|---|---|---|---|---|")
for p in MEASURED_P + BEYOND_P:
    keys = [k for k in F if k[:3] == ("head-big", "m4", p)]
    if not keys:
        continue
    beta, alpha, _ = LINKS[LAB]
    rows = []
    for k in keys:
        ws = W[k]
        slow = max(ws, key=lambda w: w["handle"])
        rows.append((F[k]["plan"], slow["render"], slow["handle"] - slow["render"],
                     sum(w["bto"] + w["bfrom"] for w in ws) * beta + sum(w["mto"] + w["mfrom"] for w in ws) * alpha,
                     F[k]["merge"], F[k]["warp"], measured(k)["total"]))
    P("| %d | %s |" % (p, " | ".join("%.2f" % med([r[i] for r in rows]) for i in range(7))))
P("")

# Best method per dataset and p.
P("### Which method is fastest (measured, 1 Gbit/s)\n")
P("| dataset | " + " | ".join("p=%d" % p for p in MEASURED_P) + " |")
P("|---|" + "---|" * len(MEASURED_P))
m4_best = 0
m4_cases = 0
w_beats = []
for n in DATASETS:
    cells = []
    for p in MEASURED_P:
        if (n, p) not in best:
            cells.append("-")
            continue
        ranked = sorted(best[(n, p)])
        t, m = ranked[0]
        tm4 = [x for x in ranked if x[1] == "m4"][0][0]
        tw = [x for x in ranked if x[1] == "weighted"][0][0]
        if p > 1:
            m4_cases += 1
            m4_best += m == "m4"
            if tw < tm4:
                w_beats.append((n, p, pct(tw, tm4)))
        cells.append("%s (m4 %+.0f%%)" % (m, pct(tm4, t)) if m != "m4" else "m4")
    P("| %s | %s |" % (n, " | ".join(cells)))
P("")
P("m4 is fastest in %d of %d cases with p > 1. Weighted beats m4 in %d: %s.\n" % (
    m4_best, m4_cases, len(w_beats),
    ", ".join("%s p=%d (%.0f%%)" % w for w in w_beats) if w_beats else "none"))

# ---- Validation ----
P("## The cost model: fitted on p <= 3, checked on p = 4, 6, 8\n")
P("Coefficients (CPU time of one core here; least squares with every term >= 0, on p <= 3):\n")
P("| dataset | family | render: per RLE sample, per scanline, per strip | worker messages: per KiB, fixed; rows: per KiB | merge: per Mpixel, per strip, fixed | swap per KiB | plan: per worker, fixed (per method), per KiB of rows | finish: per Mpixel over, fixed |")
P("|---|---|---|---|---|---|---|---|")
for n in DATASETS:
    for fam in ("sheared", "m1", "m2"):
        mo = models[(n, fam)]
        msgs = "%.3g us, %.3g ms; %.3g us" % (mo.c[0] * 1024e3, mo.c[1], mo.c_rows * 1024e3) if fam != "m1" else \
            "deflated %.3g us; %.3g us" % (mo.enc * 1024e3, mo.c_rows * 1024e3)
        if fam != "sheared":
            msgs += " (bytes: image x share^%.2f)" % mo.kappa
        P("| %s | %s | %.3g ns, %.3g us, %.3g ms | %s | %.3g ms, %.3g us, %.3g ms | %.3g us | %.3g ms, %s, %.3g us | %.3g ms, %.3g ms |" % (
            n, fam, mo.r[0] * 1e6, mo.r[1] * 1e3, mo.r[2], msgs,
            mo.m[0] * 1e6, mo.m[1] * 1e3, mo.m[2], mo.s[0] * 1024e3, mo.plan[0],
            " ".join("%s %.3g ms" % (m, v[1]) for m, v in mo.plans.items()),
            mo.plan_b * 1024e3, mo.warp[0] * 1e6, mo.warp[1]))
P("")
P("m1's render is fitted with its FRAME's handling whole (the render a worker reports for a partial "
  "includes the previous one's deflate, not when it swaps), per scanline of the whole image (it composites "
  "them all in both modes), and its bytes as a power of its slab's share of the volume (scripts/paper/slabs.py).\n")
# What slabs.py's terms rest on, measured at every p (not only the fit's).
P("Measured kappa of the partials (slabs.py: a partial's bytes are the image's times its share of the "
  "volume to the power kappa; median over the orbit of each frame's kappa, from its whole partials: m1 "
  "where it does not swap, m2 everywhere), and the fitted one:\n")
P("| dataset | family | " + " | ".join("p=%d" % p for p in MEASURED_P[1:]) + " | fitted on p <= 3 |")
P("|---|---|" + "---|" * len(MEASURED_P))
for n in DATASETS:
    for fam in ("m1", "m2"):
        cells = []
        for p in MEASURED_P[1:]:
            ks = []
            for v in VIEWS:
                ws, ws1, f = W.get((n, fam, p, v)), W.get((n, fam, 1, v)), F.get((n, fam, p, v))
                if ws and ws1 and f:
                    tot = sum(w["own"] for w in ws)
                    ks += slabs.frame_kappas([(p, f["swapped"], sum(w["bfrom"] for w in ws1),
                                               [(w["own"] / tot, w["bfrom"], w["bpeer"]) for w in ws])])
            cells.append("%.2f" % med(ks) if ks else "swaps")
        P("| %s | %s | %s | %.2f |" % (n, fam, " | ".join(cells), models[(n, fam)].kappa))
P("")
P("Measured plan and finish (the partials put \"over\" and the warp) of the coordinator, head (big), "
  "median over the orbit (ms): " + "; ".join(
      "%s %s %s" % (m, part, ", ".join("p=%d %.2f" % (p, med([F[k][part] for k in F if k[:3] == ("head-big", m, p)]))
                                   for p in MEASURED_P))
      for m in ("m1", "m2") for part in ("plan", "warp")) + ".\n")
P("**Rows sent again.** m1, m2 and weighted plan with each worker's speed, re-estimated every frame as "
  "the RLE samples the partition gave it (its strips', m1 its layers', m2 its cell rows') per ms of its "
  "last strips; the time a sample takes depends on the part of the volume a worker got "
  "(empty runs, early termination), so even on identical machines the speeds differ and the partition "
  "moves from frame to frame, and a worker is sent the rows of the scanlines (m1: layers, m2: rows) it "
  "gained and did not hold.  m3 and m4 do not move.  Fitted on p = 2, 3, per boundary between two "
  "workers and per frame (mean): " + "; ".join(
      "%s %s" % (n, ", ".join("%s %.0f KiB" % (m, models[(n, family(m))].churn[m][0] / 1024)
                              for m in SPEED_WEIGHTED))
      for n in DATASETS) + ".\n")
P("Measured spread of weighted's speeds (the largest samples per ms of a frame's workers over the "
  "smallest, median over the orbit), head (big): " + ", ".join(
      "p=%d %.2f" % (p, med([max(r) / min(r) for r in (
          [w["cost"] / w["render"] for w in W[("head-big", "weighted", p, v)] if w["cost"] > 0 and w["render"] > 0]
          for v in VIEWS) if len(r) > 1]))
      for p in MEASURED_P[1:]) + ".\n" if "head-big" in DATASETS else "")
errs = []
val = open(os.path.join(FIGS, "fig-validate.dat"), "w")
val.write("# dataset method p measured predicted err% lo hi (measured: the median frames; lo, hi: the "
          "smallest and largest of the single measurements)\n")
P("| dataset | method | " + " | ".join("p=%d meas / pred" % p for p in CHECK_P) + " |")
P("|---|---|" + "---|" * len(CHECK_P))
for n in DATASETS:
    for m in METHODS:
        cells = []
        for p in CHECK_P:
            c = measured_median(n, m, p)
            pr = model_for(n, m).predict_median(m, p)
            if c is None or pr is None:
                cells.append("-")
                continue
            e = pct(pr["total"], c["total"])
            errs.append((abs(e), n, m, p, e))
            singles = [measured_median(n, m, p, tables=(f, w)) for _, f, w in SETS]
            singles = [x["total"] for x in singles if x] or [c["total"]]
            val.write("%s %s %d %.4f %.4f %.2f %.4f %.4f\n" % (n, m, p, c["total"], pr["total"], e,
                                                           min(singles), max(singles)))
            cells.append("%.2f / %.2f (%+.0f%%)" % (c["total"], pr["total"], e))
        P("| %s | %s | %s |" % (n, m, " | ".join(cells)))
val.close()
if errs:
    a = sorted(e[0] for e in errs)
    within = sum(1 for e in a if e <= 15)
    P("\nTotal-time error over %d (dataset, method, p) cases: median %.1f%%, 90th percentile %.1f%%, "
      "largest %.1f%% (%s %s p=%d); %d of %d within 15%%.\n" % (
          len(a), statistics.median(a), a[int(0.9 * (len(a) - 1))], errs and max(errs)[0],
          max(errs)[1], max(errs)[2], max(errs)[3], within, len(a)))
    for m in METHODS:
        fa = sorted(e[0] for e in errs if e[2] == m)
        if fa:
            P("- %s: median %.1f%%, largest %.1f%%, %d of %d within 15%%" % (
                m, statistics.median(fa), fa[-1], sum(1 for e in fa if e <= 15), len(fa)))
    ex = sorted(e[0] for e in errs if e[2] != "weighted")
    P("- every method but weighted: median %.1f%%, %d of %d within 15%%" % (
        statistics.median(ex), sum(1 for e in ex if e <= 15), len(ex)))
    P("")
    repeat_section(P, SETS, SRC, METHODS, measured_median, model_for, pct, errs, models_on, (F, W))
    P("Rows sent again per frame, KiB, measured / predicted (medians over the orbit):\n")
    P("| dataset | method | " + " | ".join("p=%d" % p for p in CHECK_P) + " |")
    P("|---|---|" + "---|" * len(CHECK_P))
    for n in DATASETS:
        for m in SPEED_WEIGHTED:
            cells = []
            for p in CHECK_P:
                pr = model_for(n, m).predict_median(m, p)
                ms = [sum(w["bto"] for w in W[(n, m, p, v)]) for v in VIEWS if (n, m, p, v) in W]
                cells.append("%.0f / %.0f" % (med(ms) / 1024, pr["resent"] / 1024) if pr and ms else "-")
            P("| %s | %s | %s |" % (n, m, " | ".join(cells)))
    P("")

if BEYOND_P:
    P("### Beyond the check: head (big) measured at p = %s the same way (one run of each frame)\n" %
      ", ".join(str(p) for p in BEYOND_P))
    P("Measured against the fit on p <= 3 and the fit on p <= 8 (which the extrapolation below uses):\n")
    P("| method | " + " | ".join("p=%d meas / p<=3 fit / p<=8 fit" % p for p in BEYOND_P) + " | KiB per frame at p=%d |" % BEYOND_P[-1])
    P("|---|" + "---|" * (len(BEYOND_P) + 1))
    for m in METHODS:
        cells = []
        for p in BEYOND_P:
            c = measured_median("head-big", m, p)
            pr = model_for("head-big", m).predict_median(m, p)
            p8 = model8_for("head-big", m).predict_median(m, p)
            cells.append("%.1f / %.1f (%+.0f%%) / %.1f (%+.0f%%)" % (
                c["total"], pr["total"], pct(pr["total"], c["total"]), p8["total"], pct(p8["total"], c["total"]))
                if c and pr and p8 else "-")
        cb = measured_median("head-big", m, BEYOND_P[-1])
        P("| %s | %s | %.0f |" % (m, " | ".join(cells), cb["bytes"] / 1024 if cb else float("nan")))
    P("")
    P("Measured plan time of the coordinator, head (big), median over the orbit (ms): " + "; ".join(
        "%s %s" % (m, ", ".join("p=%d %.2f" % (p, med([F[k]["plan"] for k in F if k[:3] == ("head-big", m, p)]))
                                for p in MEASURED_P + BEYOND_P))
        for m in ("m3", "m4")) + ".\n")

# ---- The lab test bed: workers really side by side (lab_report.py) ----
from lab_report import lab_section  # noqa: E402
lab_section(OUT, P, read, by_frame, FCOLS, WCOLS, METHODS, LINKS, model_for, med)

# ---- Extrapolation ----
# A POWER2 node of 1995 against one core here: Lacroute & Levoy's shear-warp
# rendered a 256^3 medical volume in about one second on an SGI Indigo
# (SIGGRAPH '94 abstract, https://graphics.stanford.edu/papers/shear); a
# 66.7 MHz POWER2 is of that class (62.5 MHz: 73.3 SPECint92, 134.6 SPECfp92).
# So one node renders head big (225/256 of that) in about 0.88 s, and every
# CPU term of the model is scaled by that over head big's serial time here.
SP2_SERIAL = 1000.0 * 225 / 256
ser_hb = med([F[k]["serial"] for k in F if k[0] == "head-big" and k[1] == "m4" and k[2] == 1])
SP2_CPU = SP2_SERIAL / ser_hb if ser_hb > 0 else float("nan")
ext = open(os.path.join(FIGS, "fig-model.dat"), "w")
ext.write("# dataset method link p total sw comp comm\n")
for n in DATASETS:
    for m in METHODS:
        for link in LINKS:
            for p in BIG_P:
                pr = model8_for(n, m).predict_median(m, p, link, SP2_CPU if link == "sp2" else 1.0)
                if pr:
                    ext.write("%s %s %s %d %.4f %.4f %.4f %.4f\n" % (n, m, link, p, pr["total"], pr["sw"],
                                                                     pr["comp"], pr["comm"]))
ext.close()

P("## Extrapolated: machines like this one (the fit on p <= 8)\n")
for link in ("1g", "10g"):
    P("### %s\n" % LINKS[link][2])
    P("| dataset | method | " + " | ".join("p=%d" % p for p in BIG_P if p >= 8) + " | fastest at p | why it stops |")
    P("|---|---|" + "---|" * (len([p for p in BIG_P if p >= 8]) + 2))
    for n in DATASETS:
        for m in METHODS:
            mo = model8_for(n, m)
            prs = {p: mo.predict_median(m, p, link) for p in BIG_P}
            prs = {p: v for p, v in prs.items() if v}
            if not prs:
                continue
            pbest = min(prs, key=lambda p: prs[p]["total"])
            pb = prs[pbest]
            last = prs[max(prs)]
            why = stops_because(pb, last)
            P("| %s | %s | %s | %d (%.2f ms) | %s |" % (
                n, m, " | ".join("%.2f" % prs[p]["total"] for p in BIG_P if p >= 8 and p in prs),
                pbest, pb["total"], why))
    P("")

# ---- The SP2 ----
if "head-big" in DATASETS:
    P("## The paper's SP2\n")
    P("Link: %s, as measured under MPL on a POWER2 SP2 (S. Majumdar's thesis, "
      "https://sdsc.edu/~majumdar/thesis/node56.html: \"a latency of 40 micro seconds and bandwidth of "
      "40 MBytes/sec\", MPL routines).\n" % LINKS["sp2"][2])
    sp2_serial, cpu = SP2_SERIAL, SP2_CPU
    P("CPU: one SP2 node is taken to render head big serially in %.0f ms (Lacroute & Levoy's shear-warp: a "
      "256^3 medical volume in about one second on an SGI Indigo, SIGGRAPH '94, "
      "https://graphics.stanford.edu/papers/shear; a 66.7 MHz POWER2 is of that class), against %.1f ms "
      "here with one thread: every CPU term of the model is scaled by %.0f.\n" % (sp2_serial, ser_hb, cpu))
    P("| method | " + " | ".join("p=%d" % p for p in BIG_P if p >= 4) + " |")
    P("|---|" + "---|" * len([p for p in BIG_P if p >= 4]))
    sp2 = {}
    for m in METHODS:
        mo = model8_for("head-big", m)
        prs = {p: mo.predict_median(m, p, "sp2", cpu) for p in BIG_P if p >= 4}
        sp2[m] = prs
        P("| %s | %s |" % (m, " | ".join("%.0f" % prs[p]["total"] if prs[p] else "-" for p in prs)))
    P("")
    for m in ("m4", "weighted", "m1"):
        if sp2[m].get(32):
            q = sp2[m][32]
            P("- %s, head big, p = 32 on the SP2: %.0f ms predicted (busiest render %.0f, coordinator link %.0f, "
              "merge %.0f, warp %.0f, plan %.0f, swap %.0f) against the paper's 75 ms for m4." % (
                  m, q["total"], q["maxrender"], q["link"], q["merge"], q["warp"], q["plan"], q["swap"]))
    if sp2["m4"].get(32):
        # What CPU factor would the paper's 75 ms imply?
        lo, hi = 1.0, cpu * 10
        mo = model8_for("head-big", "m4")
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            t = mo.predict_median("m4", 32, "sp2", mid)["total"]
            lo, hi = (mid, hi) if t < 75 else (lo, mid)
        P("- The paper's 75 ms would need a node %.0f times slower than a core here (a serial head big in "
          "%.0f ms), against the %.0f assumed.\n" % (lo, lo * ser_hb, cpu))
    # The paper's own structure, as it describes it: every node warps its own
    # strip ("the intermediate image can be warped independently") and the
    # pieces of the 256x256 gray image are gathered (MPL), with no planning
    # per node and nothing compressed.  The model's render and warp costs,
    # the SP2's link.
    beta, alpha, _ = LINKS["sp2"]
    with open(os.path.join(FIGS, "fig-model.dat"), "a") as ext:
        for m in METHODS:
            mo = model8_for("head-big", m)
            for p in BIG_P:
                q = mo.predict_median(m, p, "sp2", cpu)
                ext.write("head-big %s sp2paper %d %.4f 0 0 0\n" % (
                    m, p, q["maxrender"] + q["warp"] / p + 256 * 256 * beta + p * alpha))
    for m in ("m4", "weighted"):
        mo = model8_for("head-big", m)
        rows = []
        for p in (8, 16, 32, 64):
            q = mo.predict_median(m, p, "sp2", cpu)
            t = q["maxrender"] + q["warp"] / p + 256 * 256 * beta + p * alpha
            rows.append("p=%d %.0f ms" % (p, t))
        P("- With the paper's structure instead (each node warps its own strip, the 64 KiB gray image "
          "gathered, no per-node planning, nothing compressed), %s on the SP2: %s." % (m, ", ".join(rows)))
    P("")
    c1 = measured_median("head-big", "m4", 1)
    P("One modern machine: head big serially in %.1f ms with one thread (median over the orbit), %.1f ms "
      "for m4 on one worker with its messages; the paper's 32 SP2 nodes took 75 ms.\n" % (ser_hb, c1["total"] if c1 else float("nan")))

# ---- Formulas (1)-(7) ----
formulas_section(OUT, P, read, DATASETS, VIEWS, W, measured_median, med, pct)
