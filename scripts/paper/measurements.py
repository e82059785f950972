"""scripts/paper/measurements.py: the study's measurements and the one the
model is fitted and checked on (model.py uses it; selfcheck.py checks it).

Each (dataset, method, p, view) is measured more than once: frames.tsv and
workers.tsv, then run.sh's REPEAT=N repeats, repeat-*.tsv, repeat2-*.tsv,
... (the same measure, the same arguments).  The model is fitted and
checked on each frame's MEDIAN measurement: of the measurements of that
frame, the one whose total on the link is the median (the lower of the two
middle ones for an even count), kept whole.  Whole, not column by column:
a frame's parts are one run's (the partition and the rows sent again of
the methods that weigh by measured speed differ from run to run, and a
frame's workers' own samples add up to the volume's only within one run),
and a run the machine slowed is slow in every part (the coordinator's
merge and the workers' render alike: README, the misses), so the median
by the total rejects it whole.  It is the rule measure.c already applies
to its RUNS runs of a frame (the run with the median critical path),
applied once more across the measurements.  The serial column, measured
once per view at the start of each measurement, is the median of theirs.
"""
import os
import statistics


def names(OUT):
    """The measurements kept in OUT, in the order they were made: (label,
    frames table, workers table).  frames/workers, then repeat-, repeat2-,
    ... while each is there (plain or .gz)."""
    have = lambda f: os.path.exists(os.path.join(OUT, f)) or os.path.exists(os.path.join(OUT, f + ".gz"))
    out = [("first", "frames.tsv", "workers.tsv")]
    i = 1
    while True:
        pre = "repeat" if i == 1 else "repeat%d" % i
        if not (have(pre + "-frames.tsv") and have(pre + "-workers.tsv")):
            return out
        out.append((pre, pre + "-frames.tsv", pre + "-workers.tsv"))
        i += 1


def median_index(n):
    """The median of n sorted values: the middle one, the lower of the two
    middle ones for an even n (two measurements: the faster, the one the
    machine slowed less)."""
    return (n - 1) // 2


def median_frames(sets, total):
    """sets: [(frames by key, workers by key)], one per measurement; total(key,
    F, W): a frame's total time.  Returns (F, W, src): for every key in any
    measurement, its median measurement's frame row (a copy, with the serial
    column the median of the measurements') and worker rows, and src[key] =
    the index in sets of the measurement it came from."""
    F, W, src = {}, {}, {}
    keys = {}   # in the order the tables have them: the model's draws follow it
    for Fs, _ in sets:
        keys.update(dict.fromkeys(Fs))
    for key in keys:
        have = [(total(key, Fs, Ws), i) for i, (Fs, Ws) in enumerate(sets) if key in Fs and key in Ws]
        if not have:
            continue
        have.sort()
        i = have[median_index(len(have))][1]
        f = dict(sets[i][0][key])
        f["serial"] = statistics.median(s[0][key]["serial"] for s in sets if key in s[0])
        F[key], W[key], src[key] = f, sets[i][1][key], i
    return F, W, src


def spread(xs):
    """How far a case's measurements disagree: (largest - smallest) over
    their median, in percent."""
    mid = statistics.median(xs)
    return 100.0 * (max(xs) - min(xs)) / mid if mid > 0 else float("nan")
