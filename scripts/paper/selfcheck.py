#!/usr/bin/env python3
"""scripts/paper/selfcheck.py DATA: checks that make paper runs before the model.

1. The fit: nnls recovers a planted linear model, and drops a column whose
   coefficient would be negative (fit.py's lstsq/nnls, on made-up rows);
   m1's and m2's partials (slabs.py): the power of the share their bytes
   fall with is recovered from planted frames (whole partials, and the
   halves of a swap when asked), the bytes predicted from it add up to
   what was planted, and the finish's "over" counts what the code does.
2. The median of the measurements (measurements.py): of three planted
   measurements of every frame, one 1.4x on a third of the frames (as the
   shared machine slows a measurement) and 0.7x on another third, the median
   frame is never the noisy one, is kept whole (its workers' rows are its own), and the fit on the
   median frames recovers the planted model where the fit on the noisy
   measurement alone does not; with two, the faster; the repeats are found
   in run.sh's order.
3. The data (measure's tables): every worker's own samples are its part of
   the volume, so a frame's workers' own samples add up to the volume's,
   the p = 1 frame's of the same view (m2's cell rows, m1's layers, the
   sheared strips: each is a partition of the volume).  (The samples a
   worker reported compositing are not compared with them: m2's own are
   voxels, a composited sample is one of a resampled slice, and with
   anisotropic spacing there are more of those.)
Exits non-zero with the first failure (file, case).
"""
import os
import sys

DATA = sys.argv[1] if len(sys.argv) > 1 else "docs/paper/data"
HERE = os.path.dirname(os.path.abspath(__file__))


def load_fit():
    """model.py's fits (fit.py) and m1's partial images (slabs.py)."""
    sys.path.insert(0, HERE)
    import fit
    return fit.lstsq, fit.nnls


def fail(msg):
    sys.exit("selfcheck: " + msg)


def check_fit():
    lstsq, nnls = load_fit()
    X = [[float(i), float((i * 7) % 5), 1.0] for i in range(40)]
    y = [3.0 * a + 0.5 * b + 2.0 for a, b, _ in X]
    c = nnls(X, y)
    for got, want in zip(c, (3.0, 0.5, 2.0)):
        if abs(got - want) > 1e-6:
            fail("nnls did not recover a planted model: %s" % c)
    y = [3.0 * a - 0.5 * b + 2.0 for a, b, _ in X]
    c = nnls(X, y)
    if c[1] != 0.0 or min(c) < 0:
        fail("nnls kept a negative coefficient: %s" % c)


def check_slabs():
    sys.path.insert(0, HERE)
    import slabs
    full, kap = 300000.0, 0.42
    shares = [0.1, 0.15, 0.2, 0.25, 0.3]
    frames = [(5, 0, full, [(s, full * s ** kap, 0.0) for s in shares]),
              (3, 0, full, [(s, full * s ** kap, 0.0) for s in (0.2, 0.3, 0.5)])]
    got = slabs.frame_kappas(frames)
    if len(got) != 2 or max(abs(k - kap) for k in got) > 1e-6:
        fail("slabs.frame_kappas did not recover kappa %.2f: %s" % (kap, got))
    # A swap at p = 8: round r sends 1/2^(r+1) of the image, 2^r slabs' worth.
    halves = [(0.125, 0.0, sum(full * c * s ** kap for c, s in slabs.peer_terms(8, 0.125)))] * 8
    if slabs.frame_kappas([(8, 1, full, halves)]) != []:
        fail("slabs.frame_kappas used a swap's halves unasked")
    got = slabs.frame_kappas([(8, 1, full, halves)], halves=True)
    if len(got) != 1 or abs(got[0] - kap) > 1e-6:
        fail("slabs.frame_kappas did not recover kappa from a swap's halves: %s" % got)
    if slabs.rounds(8) != 3 or slabs.rounds(6) is not None or slabs.rounds(1) != 0:
        fail("slabs.rounds: binary swap only at a power of two")
    rho, iw, ih = 1.5, 256, 400
    bf, bp, enc = slabs.worker_bytes(rho, kap, 6, iw, ih, 0, 0.25)
    if abs(bf - rho * iw * ih * 0.25 ** kap) > 1e-6 or bp != 0 or enc != bf:
        fail("slabs.worker_bytes: a partial without the swap")
    bf, bp, enc = slabs.worker_bytes(rho, kap, 4, iw, ih, 1, 0.25)
    want = rho * iw * ih * (0.5 * 0.25 ** kap + 0.25 * 0.5 ** kap)
    if abs(bf - rho * iw * ih / 4) > 1e-6 or abs(bp - want) > 1e-6 or \
            abs(enc - rho * iw * ih * 0.5 * 0.25 ** kap) > 1e-6:
        fail("slabs.worker_bytes: a worker of a swap at p = 4")
    if slabs.over_pixels("m1", 6, iw, ih, 0, [ih] * 5 + [0]) != 5 * iw * ih or \
            slabs.over_pixels("m1", 8, iw, ih, 1, [50] * 8) != 0 or \
            slabs.over_pixels("m2", 3, iw, ih, 0, [10, 20, 30]) != 60 * iw or \
            slabs.over_pixels("sheared", 3, iw, ih, 0, [10, 20, 30]) != 0:
        fail("slabs.over_pixels does not count what sw_cengine_finish puts over")


def check_median():
    sys.path.insert(0, HERE)
    import random
    import tempfile
    import measurements
    _, nnls = load_fit()
    rng = random.Random(16)
    mu, kappa = 2.0e-5, 0.10   # planted merge: per pixel, fixed (ms)
    keys = [("planted", "m4", p, v) for p in (1, 2, 3, 4) for v in range(12)]
    px = {k: 30000.0 * k[2] + 1000.0 * k[3] for k in keys}
    # The noisy measurement: 1.4x on a third of the frames, 0.7x on another.
    noise = {k: rng.choice((1.4, 0.7, None)) for k in keys}
    slow = {k for k in keys if noise[k]}
    sets = []
    for j in range(3):
        F, W = {}, {}
        for k in keys:
            t = mu * px[k] + kappa
            t *= noise[k] if j == 2 and k in slow else 1.0 + rng.uniform(-0.01, 0.01)
            F[k] = {"merge": t, "serial": 1.0 + j}
            W[k] = [{"px": px[k], "m": j}]
        sets.append((F, W))
    total = lambda k, F, W: F[k]["merge"]
    F, W, src = measurements.median_frames(sets, total)
    if set(F) != set(keys):
        fail("measurements.median_frames lost frames")
    bad = [k for k in slow if src[k] == 2]
    if bad:
        fail("measurements.median_frames kept a planted noisy measurement of %s" % (bad[0],))
    if any(W[k][0]["m"] != src[k] or F[k]["merge"] != sets[src[k]][0][k]["merge"] for k in keys):
        fail("measurements.median_frames mixed a frame's rows from two measurements")
    if any(F[k]["serial"] != 2.0 for k in keys):
        fail("measurements.median_frames: the serial column is not the median of the measurements'")
    fit = lambda Fd: nnls([[px[k], 1.0] for k in keys], [Fd[k]["merge"] for k in keys])
    got, noisy = fit(F), fit(sets[2][0])
    if abs(got[0] / mu - 1) > 0.02 or abs(got[1] / kappa - 1) > 0.05:
        fail("the fit on the median frames did not recover the planted merge: %s" % got)
    if abs(noisy[0] / mu - 1) < 0.05 and abs(noisy[1] / kappa - 1) < 0.05:
        fail("the planted slow measurement is too mild to test the median: %s" % noisy)
    F2, _, _ = measurements.median_frames(sets[1:], total)
    if any(F2[k]["merge"] != min(s[0][k]["merge"] for s in sets[1:]) for k in keys):
        fail("measurements.median_frames: of two measurements, not the faster")
    if abs(measurements.spread([1.0, 1.2, 1.1]) - 100 * 0.2 / 1.1) > 1e-9:
        fail("measurements.spread")
    with tempfile.TemporaryDirectory() as d:
        for f in ("frames.tsv", "workers.tsv", "repeat-frames.tsv.gz", "repeat-workers.tsv",
                  "repeat2-frames.tsv", "repeat2-workers.tsv.gz", "repeat4-frames.tsv", "repeat4-workers.tsv"):
            open(os.path.join(d, f), "w").close()
        got = [x[0] for x in measurements.names(d)]
        if got != ["first", "repeat", "repeat2"]:
            fail("measurements.names: %s (the repeats in run.sh's order, up to the first missing)" % got)


def rows(path):
    import gzip
    path = path if os.path.exists(path) else path + ".gz"
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        for ln, line in enumerate(f, 1):
            if line.strip() and not line.startswith("#"):
                yield ln, line.rstrip("\n").split("\t")


def check_samples(name, own_col):
    path = os.path.join(DATA, name)
    frames, total = {}, {}
    for ln, v in rows(path):
        if len(v) <= own_col:
            continue   # a table from before the own samples were written
        key = (v[0], v[1], int(v[2]), int(v[3]))
        own = float(v[own_col])
        frames[key] = frames.get(key, 0.0) + own
    for (n, m, p, view), s in frames.items():
        if p == 1:
            total[(n, m, view)] = s
    checked = 0
    for (n, m, p, view), s in frames.items():
        t = total.get((n, m, view))
        if t is None or p == 1:
            continue
        checked += 1
        if abs(s - t) > 1e-3 * t + 1:
            fail("%s: %s %s p=%d view %d: the workers' own samples add up to %.0f, the volume's are %.0f" % (
                path, n, m, p, view, s, t))
    return checked


check_fit()
check_slabs()
check_median()
sys.path.insert(0, HERE)
import measurements  # noqa: E402
n = sum(check_samples(w, 18) for _, _, w in measurements.names(DATA)) + check_samples("plan-workers.tsv", 9)
if n == 0:
    fail("no frame in %s has the workers' own samples" % DATA)
print("selfcheck: fit, the median of the measurements and %d frames' own samples consistent" % n, file=sys.stderr)
