"""scripts/paper/repeat_report.py: the section of docs/paper/results.md that
sets the model's error against the measurements' own spread (model.py calls
it): every case of p = 4, 6, 8 measured more than once the same way
(frames/workers and run.sh's REPEAT=N repeats, measurements.py), the model
fitted and checked on each frame's median measurement."""
import statistics

import measurements


def within(a, lim=15.0):
    return sum(1 for x in a if x <= lim)


def summary(a):
    """median, cases within 15%, largest of absolute errors a."""
    return "%.1f%%, %d of %d, %.1f%%" % (statistics.median(a), within(a), len(a), max(a)) if a else "-"


def repeat_section(P, SETS, SRC, METHODS, measured_median, model_for, pct, errs, single_models, median_tables):
    """SETS: [(label, frames by key, workers by key)], every measurement;
    SRC[key]: the index of the one each median frame came from; errs: the
    model's errors against the median measurement, (abs, dataset, method,
    p, signed); single_models(tables): model_for of the model fitted on
    those tables alone; median_tables: (F, W) of the median frames."""
    if len(SETS) < 2:
        return
    labels = [s[0] for s in SETS]
    tabs = [(f, w) for _, f, w in SETS]
    P("### The model's error against the measurements' own spread\n")
    used = [sum(1 for k, i in SRC.items() if i == j and k[2] <= 8) for j in range(len(SETS))]
    P("Every frame of p <= 8 was measured %d times the same way (%s).  The model is fitted (p <= 3) "
      "and checked (p = 4, 6, 8) on each frame's median measurement, kept whole (measurements.py: the "
      "measurement of that frame whose total is the median); the median frames came from %s.  "
      "\"Spread\": how far a case's %d measurements disagree, (largest - smallest) over their median, of "
      "the case's total (median over the orbit).  The model of the median is also set against each "
      "single measurement, and, as before, a model fitted and checked on one measurement alone.\n" % (
          len(SETS), ", ".join("%s: %s" % (l, n) for l, n in zip(labels, ("frames/workers.tsv",) +
                                                                      tuple("%s-*.tsv" % x for x in labels[1:]))),
          ", ".join("%s %d" % (l, u) for l, u in zip(labels, used)), len(SETS)))
    singles = [single_models(t) for t in tabs]
    rows = []   # (dataset, method, p, median total, predicted, err, [single totals], [own-fit errs], spread)
    for _, n, m, p, e in errs:
        c = measured_median(n, m, p, tables=median_tables)
        pr = model_for(n, m).predict_median(m, p)
        ts = [measured_median(n, m, p, tables=t) for t in tabs]
        if not (c and pr and all(ts)):
            continue
        own = []
        for t, sm in zip(ts, singles):
            q = sm(n, m).predict_median(m, p)
            own.append(pct(q["total"], t["total"]) if q else float("nan"))
        rows.append((n, m, p, c["total"], pr["total"], e, [t["total"] for t in ts], own,
                     measurements.spread([t["total"] for t in ts])))
    head = "| method | error against the median: median, within 15%, largest | " + " | ".join(
        "against %s alone" % l for l in labels) + " | " + " | ".join(
        "fitted and checked on %s alone" % l for l in labels) + \
        " | spread: median, largest | cases whose spread exceeds the model's error |"
    P(head)
    P("|" + "---|" * (4 + 2 * len(labels)))
    for m in METHODS + ["all"]:
        rs = [r for r in rows if m == "all" or r[1] == m]
        if not rs:
            continue
        sp = [r[8] for r in rs]
        P("| %s | %s | %s | %s | %.1f%%, %.1f%% | %d of %d |" % (
            m if m != "all" else "all %d" % len(rs), summary([abs(r[5]) for r in rs]),
            " | ".join(summary([abs(pct(r[4], r[6][i])) for r in rs]) for i in range(len(labels))),
            " | ".join(summary([abs(r[7][i]) for r in rs]) for i in range(len(labels))),
            statistics.median(sp), max(sp), sum(1 for r in rs if r[8] > abs(r[5])), len(rs)))
    P("")
    P("Case by case: each measurement's total, the median frames', the prediction and its error, the "
      "spread; \"yes\" where the measurements disagree by more than the model's error (the model is "
      "then as close as the measurement can say):\n")
    P("| dataset | method | p | " + " | ".join(labels) + " | median frames | predicted | error | spread | spread > error |")
    P("|---|---|---|" + "---|" * (len(labels) + 5))
    for n, m, p, c, pr, e, ts, _, sp in rows:
        P("| %s | %s | %d | %s | %.2f | %.2f | %+.1f%% | %.0f%% | %s |" % (
            n, m, p, " | ".join("%.2f" % t for t in ts), c, pr, e, sp, "yes" if sp > abs(e) else "no"))
    P("")
    out = [(n, m, p, labels[i], pct(pr, ts[i]), merge_ratio(tabs[i], median_tables, n, m, p))
           for n, m, p, _, pr, _, ts, _, _ in rows for i in range(len(labels)) if abs(pct(pr, ts[i])) > 15]
    if out:
        P("Where the model of the median is outside 15%% of a single measurement (and the coordinator's "
          "merge in that measurement over the median frames', median over the orbit: a ratio well away "
          "from 1 says the machine ran at another speed in that measurement; where a frame's measurements "
          "partition alike the merge is the same work): %s.\n" % "; ".join(
              "%s %s p=%d against %s %+.0f%% (merge %.2fx)" % x for x in out))


def merge_ratio(tab, median_tables, n, m, p):
    """The coordinator's merge in one measurement over the median frames',
    median over the views both have."""
    F, MF = tab[0], median_tables[0]
    rs = sorted(F[k]["merge"] / MF[k]["merge"] for k in F
                if k[:3] == (n, m, p) and k in MF and MF[k]["merge"] > 0)
    return rs[len(rs) // 2] if rs else float("nan")
