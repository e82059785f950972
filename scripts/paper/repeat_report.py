"""scripts/paper/repeat_report.py: the section of docs/paper/results.md that
sets the model's error against the measurement's own (model.py calls it):
every case of p = 4, 6, 8 measured a second time the same way
(repeat-*.tsv, run.sh's REPEAT=1)."""
import os
import statistics


def repeat_section(OUT, P, read, by_frame, FCOLS, WCOLS, METHODS, measured_median, model_for, pct, errs):
    """The model's error against the measurement's own: the same frames
    measured a second time (repeat-*.tsv, the same measure and arguments),
    case by case.  "Within 15%" both ways: the median over a method's cases,
    and every case."""
    if not os.path.exists(os.path.join(OUT, "repeat-frames.tsv")) and \
            not os.path.exists(os.path.join(OUT, "repeat-frames.tsv.gz")):
        return
    rep = (by_frame(read(os.path.join(OUT, "repeat-frames.tsv"), FCOLS), False),
           by_frame(read(os.path.join(OUT, "repeat-workers.tsv"), WCOLS), True))
    F = by_frame(read(os.path.join(OUT, "frames.tsv"), FCOLS), False)
    P("### The model's error against the measurement's own spread\n")
    P("Each (dataset, method, p) of p = 4, 6, 8 measured a second time the same way "
      "(repeat-*.tsv).  \"Repeat\": how far the second measurement's total is from the first, "
      "the one the model is checked against above.  Within 15% is counted both ways: the median "
      "of a method's 18 cases (the aggregate target), and case by case; and the model's error "
      "against the repeat, and against the mean of the two measurements.\n")
    P("| method | median error | median within 15%? | cases within 15% | largest | repeat vs first: median, largest | error vs the repeat: median, cases within 15% | vs the mean of both: median, cases within 15% | outside 15% of the first, within 15% of the repeat |")
    P("|---|---|---|---|---|---|---|---|---|")
    outside = []
    for m in METHODS:
        es, er, em, reps, rescued = [], [], [], [], 0
        for _, n, _, p, e in (x for x in errs if x[2] == m):
            c, r = measured_median(n, m, p), measured_median(n, m, p, tables=rep)
            pr = model_for(n, m).predict_median(m, p)
            if not (c and r and pr):
                continue
            rr = pct(r["total"], c["total"])
            e2 = pct(pr["total"], r["total"])
            es.append(abs(e))
            er.append(abs(e2))
            em.append(abs(pct(pr["total"], (c["total"] + r["total"]) / 2)))
            reps.append(abs(rr))
            if abs(e) > 15:
                rescued += abs(e2) <= 15
                outside.append((m, n, p, e, rr, e2, same_work(rep, F, n, m, p)))
        if not es:
            continue
        w = lambda a: sum(1 for x in a if x <= 15)
        P("| %s | %.1f%% | %s | %d of %d | %.1f%% | %.1f%%, %.0f%% | %.1f%%, %d of %d | %.1f%%, %d of %d | %d of %d |" % (
            m, statistics.median(es), "yes" if statistics.median(es) <= 15 else "no", w(es), len(es),
            max(es), statistics.median(reps), max(reps), statistics.median(er), w(er), len(er),
            statistics.median(em), w(em), len(em), rescued, len(es) - w(es)))
    P("")
    if outside:
        P("Cases outside 15% (error against the first measurement; the repeat against the first; "
          "the error against the repeat; the coordinator's merge of the same view, first over "
          "repeat, median over the orbit): " + "; ".join(
              "%s %s p=%d %+.0f%% (%+.0f%%, %+.0f%%, merge %.2fx)" % x for x in outside) + ".\n")
        allr = sorted((same_work(rep, F, n, m, p), n, m, p) for _, n, m, p, _ in errs)
        allr = [x for x in allr if x[0] == x[0]]
        hi = [x for x in allr if x[0] > 1.2]
        lo = [x for x in allr if x[0] <= 1.2]
        P("Where the two measurements partition alike, the merge is the same work (the same strips "
          "inflated and copied), so a ratio well above 1 says the machine itself ran slower during "
          "the first measurement of that case, not that the model is wrong there.  Over the %d cases "
          "the ratio lies in %.2f-%.2f, but for %s.\n" % (
              len(allr), lo[0][0] if lo else float("nan"), lo[-1][0] if lo else float("nan"),
              ", ".join("%s %s p=%d (%.2f)" % (n, m, p, r) for r, n, m, p in hi) if hi else "none"))


def same_work(rep, F, n, m, p):
    """The coordinator's merge in the first measurement over the repeat's,
    median over the views both have: the same strips' work, by the clock."""
    rs = sorted(F[k]["merge"] / rep[0][k]["merge"] for k in F
                if k[:3] == (n, m, p) and k in rep[0] and rep[0][k]["merge"] > 0)
    return rs[len(rs) // 2] if rs else float("nan")
