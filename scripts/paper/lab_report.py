"""scripts/paper/lab_report.py: the lab cross-check's section of
docs/paper/results.md (model.py calls it): the frames of scripts/paper/lab.sh
(workers side by side on the lab test bed) against the isolation
measurement of the same orbit, combined as model.py combines every frame."""
import os


def lab_section(OUT, P, read, by_frame, FCOLS, WCOLS, METHODS, LINKS, model_for, med):
    """Writes the section with P when OUT holds lab.tsv (or .gz); else nothing."""
    lpath = os.path.join(OUT, "lab.tsv")
    if not (os.path.exists(lpath) or os.path.exists(lpath + ".gz")):
        return
    LAB_SHARE = 0.5   # scripts/paper/lab.sh's default, SHARE=50
    lab = read(lpath, ["p", "method", "view", "ms", "bto", "rmax", "rsum"])
    # The isolation measurement of the lab's orbit (run.sh: measure with
    # lab.sh's views), the same views, methods and p.
    LF = by_frame(read(os.path.join(OUT, "lab-iso-frames.tsv"), FCOLS), False)
    LW = by_frame(read(os.path.join(OUT, "lab-iso-workers.tsv"), WCOLS), True)
    nviews = len({int(r["view"]) for r in lab})
    P("## Cross-check: workers side by side on the lab test bed\n")
    P("scripts/paper/lab.sh: head (big), bench's orbit of %d views (one frame in flight, one thread a "
      "worker), p workstations each held to %.0f%% of a core (so that 3 share the 2 cores beside the "
      "coordinator), 1 Gbit/s links shaped with tc; and measure (each engine alone) on the same "
      "orbit.  Each lab frame (wall time) against the isolation measurement of the same view, "
      "method and p, combined as above with the workers' CPU times divided by the share and the "
      "link of the bytes the lab frame really sent.  bench starts its workers afresh, so the first "
      "frames of each axis carry rows, which the isolation runs had warmed up: those rows are "
      "costed with the model's terms (the link, inflating at the worker, the plan), and the last "
      "column keeps only the frames that sent less than 64 KiB.\n" % (nviews, 100 * LAB_SHARE))
    cal = os.path.join(OUT, "lab-calibration.txt")
    if os.path.exists(cal):
        P("What the coordinator printed when the workers joined:\n")
        for line in open(cal):
            P("    " + line.rstrip())
        P("")
    P("| p | method | frames | lab ms (median) | isolation, combined (median) | lab / isolation, median (range) | frames without rows: lab / isolation | their slowest render: lab / isolation | their frame less that render: lab, isolation (ms) |")
    P("|---|---|---|---|---|---|---|---|---|")
    beta, alpha, _ = LINKS["1g"]
    for p in sorted({int(r["p"]) for r in lab}):
        for m in METHODS:
            rows = [r for r in lab if int(r["p"]) == p and r["method"] == m]
            if not rows or ("head-big", m, p, 0) not in LF:
                continue
            mo = model_for("head-big", m)
            lm, im, ratio, clean = [], [], [], []
            for r in rows:
                key = ("head-big", m, p, int(r["view"]))
                if key not in LF:
                    continue
                f, ws = LF[key], LW[key]
                extra = max(r["bto"] - sum(w["bto"] for w in ws), 0.0)
                path = max(w["handle"] + w["swap"] for w in ws) / LAB_SHARE
                link_coord = (sum(w["bfrom"] for w in ws) + r["bto"]) * beta + \
                    sum(w["mto"] + w["mfrom"] for w in ws) * alpha
                t = f["plan"] + mo.plan_b * extra + path + mo.c_rows * extra / LAB_SHARE + \
                    link_coord + f["merge"] + f["warp"]
                lm.append(r["ms"])
                im.append(t)
                ratio.append(r["ms"] / t)
                if r["bto"] < 65536:
                    slow = max(w["render"] for w in ws)
                    clean.append((r["ms"] / t, r["rmax"] / slow if slow > 0 else float("nan"),
                                  r["ms"] - r["rmax"], t - slow / LAB_SHARE))
            if not ratio:
                continue
            P("| %d | %s | %d | %.1f | %.1f | %.2f (%.2f-%.2f) | %s | %s | %s |" % (
                p, m, len(ratio), med(lm), med(im), med(ratio), min(ratio), max(ratio),
                "%.2f (%d frames)" % (med([c[0] for c in clean]), len(clean)) if clean else "none",
                "%.2f" % med([c[1] for c in clean]) if clean else "-",
                "%.1f, %.1f" % (med([c[2] for c in clean]), med([c[3] for c in clean])) if clean else "-"))
    P("")
