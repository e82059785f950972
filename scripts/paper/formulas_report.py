"""scripts/paper/formulas_report.py: the section of docs/paper/results.md on
the paper's formulas (1)-(7) against the measured best partition (model.py
calls it): the busiest worker's cost under m4 and weighted, and the strip
sizes as printed, exact (m4) and of the fastest sheared partition measured
(formulas.tsv, measure --formulas)."""
import math
import os


def formulas_section(OUT, P, read, DATASETS, VIEWS, W, measured_median, med, pct):
    P("## The paper's formulas against the measured best partition\n")
    P("m4 is the paper's equal-footprint partition (sw_partition_footprint, the exact sizes formulas (1)-(7) "
      "approximate; tests/m4_paper.c holds the printed formulas and their errors); weighted is the split by "
      "measured cost.  Where both were measured, the cost each gives the busiest worker:\n")
    P("| dataset | p | busiest worker's RLE cost, m4 / weighted | m4 total / weighted total (ms) | difference |")
    P("|---|---|---|---|---|")
    for n in DATASETS:
        for p in (2, 3, 4, 6, 8):
            cm4, cw = [], []
            for v in VIEWS:
                a, b = W.get((n, "m4", p, v)), W.get((n, "weighted", p, v))
                if a and b:
                    cm4.append(max(w["cost"] for w in a))
                    cw.append(max(w["cost"] for w in b))
            t4, tw = measured_median(n, "m4", p), measured_median(n, "weighted", p)
            if cm4 and t4 and tw:
                P("| %s | %d | %.3g / %.3g (%+.0f%%) | %.2f / %.2f | %+.0f%% |" % (
                    n, p, med(cm4), med(cw), pct(med(cm4), med(cw)), t4["total"], tw["total"],
                    pct(t4["total"], tw["total"])))
    P("")

    # The printed formulas against the measured best partition, strip by strip.
    fpath = os.path.join(OUT, "formulas.tsv")
    if os.path.exists(fpath) or os.path.exists(fpath + ".gz"):
        FM = {}
        for r in read(fpath, ["name", "p", "view", "case", "t", "n", "ex0", "ex1", "exmid", "pa0", "pa1", "pamid"]):
            FM[(r["name"], int(r["p"]), int(r["view"]))] = r
        P("### Strip sizes: formulas (1)-(7) as printed, the exact equal-area sizes (m4), and the fastest "
          "sheared partition measured\n")
        P("Sizes in scanlines of the intermediate image, medians over the orbit; the end strip (worker 0) and the "
          "middle one (worker p/2).  \"undefined\": the printed formula divides by zero or has fewer strips "
          "than parts there.\n")
        P("| dataset | p | fastest measured | its end / middle | exact (m4) end / middle | printed end / middle | printed vs fastest, end | views where printed is undefined or negative |")
        P("|---|---|---|---|---|---|---|---|")
        for n in DATASETS:
            for p in (2, 3, 4, 6, 8):
                ranked = sorted((measured_median(n, m, p)["total"], m) for m in ("m3", "m4", "weighted")
                                if measured_median(n, m, p))
                if not ranked:
                    continue
                bm = ranked[0][1]
                ends, mids, ex0, exm, pa0, pam = [], [], [], [], [], []
                bad = 0
                for v in VIEWS:
                    ws = sorted(W.get((n, bm, p, v), []), key=lambda w: w["k"])
                    fm = FM.get((n, p, v))
                    if not ws or not fm:
                        continue
                    ends.append(ws[0]["rows"])
                    mids.append(ws[p // 2]["rows"])
                    ex0.append(fm["ex0"])
                    exm.append(fm["exmid"])
                    if math.isnan(fm["pa0"]) or fm["pa0"] < 0 or fm["pamid"] < 0:
                        bad += 1
                    else:
                        pa0.append(fm["pa0"])
                        pam.append(fm["pamid"])
                if not ends:
                    continue
                printed = "%.0f / %.0f" % (med(pa0), med(pam)) if pa0 else "undefined"
                diff = "%+.0f%%" % pct(med(pa0), med(ends)) if pa0 and med(ends) > 0 else "-"
                P("| %s | %d | %s | %.0f / %.0f | %.0f / %.0f | %s | %s | %d of %d |" % (
                    n, p, bm, med(ends), med(mids), med(ex0), med(exm), printed, diff, bad, len(ends)))
        P("")
