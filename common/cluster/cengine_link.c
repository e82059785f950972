/* cengine_link.c: what a worker's link costs the plan: the level its strips
 * come back at (raw, SW_FRAME_RAW, or the worker's own level), chosen from
 * the link's measured rate,
 * the worker's render time and what inflating its strips costs the
 * coordinator; and the dead band on the weighted shares. */
#include "cengine_int.h"

#include <math.h>
#include <string.h>

/* Each strip's figures weigh this much against the decayed sums. */
#define SW__WIRE_KEEP 0.875
/* A decision changes only when the link is this far past the threshold, so
 * that a link measured near it does not switch the level every frame. */
#define SW__WIRE_MARGIN 1.1

void
sw__cengine_link_reset(sw_cengine *ce, int id)
{
  sw__cworker *w = &ce->w[id];
  w->zraw = w->zwire = w->zms = w->sraw = w->sms = w->rraw = w->rms = 0.0;
  w->uraw = w->uwire = 0.0;
  w->nbrate = w->bnext = 0;
  w->stored = 0;
  w->held = 0.0;
}

void
sw_cengine_strip_wire(sw_cengine *ce, int id, double raw, double wire, double ms,
                      double render_ms)
{
  /* A stored zlib stream is a little longer than its raw bytes. */
  sw_cengine_strip_body(ce, id, raw, wire, ms, render_ms, wire < 0.99 * raw, raw);
}

void
sw_cengine_strip_body(sw_cengine *ce, int id, double raw, double wire, double ms,
                      double render_ms, int zlib, double runs)
{
  if (id < 0 || id >= ce->nworkers || !(raw > 0) || !(wire > 0) || !(ms >= 0) || !isfinite(ms) ||
      !(runs > 0) || !isfinite(runs))
    return;
  sw__cworker *w = &ce->w[id];
  w->uraw = w->uraw * SW__WIRE_KEEP + raw;
  w->uwire = w->uwire * SW__WIRE_KEEP + (runs < raw ? runs : raw);
  if (render_ms > 0 && isfinite(render_ms)) {
    w->rraw = w->rraw * SW__WIRE_KEEP + raw;
    w->rms = w->rms * SW__WIRE_KEEP + render_ms;
  }
  if (zlib && wire < 0.99 * raw) {
    w->zraw = w->zraw * SW__WIRE_KEEP + raw;
    w->zwire = w->zwire * SW__WIRE_KEEP + wire;
    w->zms = w->zms * SW__WIRE_KEEP + ms;
  } else {
    w->sraw = w->sraw * SW__WIRE_KEEP + raw;
    w->sms = w->sms * SW__WIRE_KEEP + ms;
  }
}

void
sw_cengine_strip_arrival(sw_cengine *ce, int id, double wire, double span_ms)
{
  if (id < 0 || id >= ce->nworkers || !(wire >= SW_CENGINE_ARRIVAL_MIN) || !isfinite(wire) ||
      !(span_ms >= 0) || !isfinite(span_ms))
    return;
  sw__cworker *w = &ce->w[id];
  w->brate[w->bnext] = span_ms > 0 ? wire / span_ms : INFINITY;
  w->bnext = (w->bnext + 1) % SW__ARRIVALS;
  if (w->nbrate < SW__ARRIVALS)
    w->nbrate++;
}

/* The median of the arrivals' rates (of an even count, the lower middle):
 * one strip read in a burst after a warp (memory speed) or stalled behind
 * one (our window closed) moves it not at all. */
static double
sw__arrival_rate(const sw__cworker *w)
{
  double r[SW__ARRIVALS];
  const int n = w->nbrate;
  memcpy(r, w->brate, (size_t)n * sizeof *r);
  for (int i = 1; i < n; i++)
    for (int j = i; j > 0 && r[j - 1] > r[j]; j--) {
      double t = r[j];
      r[j] = r[j - 1];
      r[j - 1] = t;
    }
  return n > 0 ? r[(n - 1) / 2] : 0.0;
}

/* The link the strips take (bytes per ms): the faster of the one our
 * writes measured and the one the strips' arrival did.  Each is a low
 * reading when the other end is busy (the worker not reading our rows while
 * it renders; our reads stalled while we warp, which closes the window on
 * its strip), and a link is never slower than what crossed it.  On the lab
 * at 1 Gbit/s (125 000 bytes/ms) our writes measured 17 000-590 000, which
 * alone sent strips deflated in 7 of 13 runs, and the arrivals 25 000
 * to 8 800 000 (a strip read in one burst after a warp): their median of
 * the last five.  A strip read in no measurable time: memory. */
double
sw__cengine_link(const sw__cworker *w)
{
  double back = sw__arrival_rate(w);
  return back > w->link ? back : w->link;
}

/* Per raw byte of its strips, stored costs 1 / link of the link's time
 * (sw__cengine_link: the faster of our writes' reading and the strips').
 * Deflated costs 1 / (ratio link) of it, plus the deflate on the worker and
 * the inflate on the coordinator, whose time is the serial part of every
 * frame: the coordinator measures its inflate (its decode and merge of a
 * deflated strip, less a stored one's, per raw byte), not the worker's
 * deflate, which zlib does 2-4x slower than it inflates at level 1: taken
 * as at least the inflate.  With frames in flight the link carries one
 * frame's strips while the worker renders the next, so a link faster than
 * the worker's render (its render ms per raw byte) is never the stage the
 * frame waits for; but only half the render counts: at most three frames
 * are in flight, the last one's strips wait for the link, and a link
 * taking most of the render showed (raw cthead bands at 100 Mbit/s, their
 * link 0.75 of the render: median frames 7.5 ms against 5.4 deflated).
 * So: raw unless the link is slower than both half the worker's render
 * and the compressor (the deflated path), where deflating takes the bytes
 * off the stage that is in the way.  On the lab's bonsai
 * (README, issue 12) a worker renders 800 KiB of strips in 11-14 ms, a
 * 1 Gbit/s link carries them in 6.6: stored; at 100 Mbit/s the link takes
 * 66 ms against 17 deflated: deflated. */
int
sw_cengine_strips_stored(sw_cengine *ce, int id)
{
  if (id < 0 || id >= ce->nworkers)
    return 0;
  sw__cworker *w = &ce->w[id];
  const double link = sw__cengine_link(w);
  if (isinf(link) && link > 0)
    return w->stored = 1;   /* loopback, or no link time: memory is faster than any compressor */
  if (!(link > 0) || !(w->zraw > 0))
    return w->stored = 0;   /* not measured: the worker's own level */
  double inflate = w->zms / w->zraw - (w->sraw > 0 ? w->sms / w->sraw : 0.0);
  double ratio = w->zraw / w->zwire;
  if (!(inflate > 0) || !(ratio > 1))
    return w->stored = 1;   /* deflating saves nothing measurable */
  /* The raw path's bytes on the link per raw byte: run-coded, under 1,
   * counted on every strip (a deflated one's floats too), so that a worker
   * deflating on a link read low is priced by what it would send. */
  const double sratio = w->uraw > 0 && w->uwire > 0 ? w->uwire / w->uraw : 1.0;
  double stored = sratio / link, deflated = 1.0 / (ratio * link) + 2.0 * inflate;
  double render = w->rraw > 0 ? 0.5 * w->rms / w->rraw : 0.0;
  double other = render > deflated ? render : deflated;
  if (w->stored ? stored > other * SW__WIRE_MARGIN : stored * SW__WIRE_MARGIN < other)
    w->stored = !w->stored;
  return w->stored;
}

int
sw_cengine_strips_asked_raw(const sw_cengine *ce, int id)
{
  return id >= 0 && id < ce->nworkers && ce->w[id].stored;
}

/* The dead band on the shares.  The weighted split follows each worker's
 * speed, which moves a little every frame (more on a lab, where the
 * workers' times are noisier), and every move of a strip's border sends the
 * worker the rows it lacks beyond it: on the lab's bonsai, megabytes for a
 * balance a few percent better.  So the shares move only when the frame
 * time they gain (the slowest worker's planned cost over its speed, at the
 * current speeds, under the shares last used against the new ones) is more
 * than the link time the move costs (the most any worker's link takes to
 * carry the rows the new strips read and the old ones would not have, of
 * those it lacks).  A link not measured or on loopback costs nothing, so
 * there the shares follow the speeds every frame.  The strips only choose
 * who renders a scanline: the image is the same either way. */

/* The slowest worker's planned time (ms) under parts (p workers, ids, at
 * speeds speed, fixed ms a strip fixed_ms or NULL), and into lack[] the
 * bytes each one's strip reads that it lacks (span: scratch of the
 * encoding's layers). */
static double
sw__shares_cost(sw_cengine *ce, const sw_strip *parts, int p, const int *ids,
                const double *speed, const double *fixed_ms, sw_rowspan *span, uint64_t *lack)
{
  const sw__cframe *F = ce->fr;
  double t = 0.0;
  for (int k = 0; k < p; k++) {
    lack[k] = 0;
    if (parts[k].v1 <= parts[k].v0)
      continue;
    double ms = sw_planes_cost(&F->pf, parts[k].v0, parts[k].v1) / speed[k];
    if (fixed_ms != NULL)
      ms += fixed_ms[k];
    t = ms > t ? ms : t;
    sw_planes_strip_rows(&F->pf, parts[k].v0, parts[k].v1, span);
    lack[k] = sw_rowplan_lacking(&ce->w[ids[k]].rows, F->enc, F->f.axis, &ce->pax[F->f.axis],
                                 span);
  }
  return t;
}

int
sw__cengine_hold_shares(sw_cengine *ce, const int *ids, double *speed, const double *rate,
                        const double *fixed_ms, int p, sw_strip *split, int *have, sw_diag *diag)
{
  int held = 1, priced = 0;
  *have = 0;
  for (int k = 0; k < p; k++) {
    const sw__cworker *w = &ce->w[ids[k]];
    held &= w->held > 0;
    const double link = sw__cengine_link(w);
    priced |= link > 0 && !isinf(link);
  }
  if (held && priced && p > 1) {
    const sw__cframe *F = ce->fr;
    const size_t L = F->enc->layers;
    if (sw_grow((void **)&ce->spans, &ce->spans_cap, L ? L : 1, sizeof *ce->spans))
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    double hold[SW_CENGINE_MAX_WORKERS];
    for (int k = 0; k < p; k++)
      hold[k] = ce->w[ids[k]].held;
    sw_strip now[SW_CENGINE_MAX_WORKERS], old[SW_CENGINE_MAX_WORKERS];
    int err = sw_planes_weighted(now, p, &F->pf, 0, F->f.height, speed);
    if (!err)
      err = sw_planes_weighted(old, p, &F->pf, 0, F->f.height, hold);
    if (err)
      return sw_diag_set(diag, err, "cluster: partitioning %d scanlines over %d workers failed",
                         F->f.height, p);
    uint64_t lnow[SW_CENGINE_MAX_WORKERS], lold[SW_CENGINE_MAX_WORKERS];
    double tnow = sw__shares_cost(ce, now, p, ids, rate, fixed_ms, ce->spans, lnow);
    double told = sw__shares_cost(ce, old, p, ids, rate, fixed_ms, ce->spans, lold);
    double link_ms = 0.0;
    for (int k = 0; k < p; k++) {
      const double link = sw__cengine_link(&ce->w[ids[k]]);
      if (lnow[k] > lold[k] && link > 0 && !isinf(link)) {
        double ms = (double)(lnow[k] - lold[k]) / link;
        link_ms = ms > link_ms ? ms : link_ms;
      }
    }
    sw__cengine_trace("band frame=%u gain=%.3f link_ms=%.3f told=%.3f tnow=%.3f hold=%d\n",
                      F->frame_id, told - tnow, link_ms, told, tnow, told - tnow <= link_ms);
    if (told - tnow <= link_ms) {
      /* Counted only where the split would have moved. */
      for (int k = 0; k < p; k++)
        if (now[k].v0 != old[k].v0 || now[k].v1 != old[k].v1) {
          ce->shares_held++;
          break;
        }
      memcpy(speed, hold, (size_t)p * sizeof *speed);
      memcpy(split, old, (size_t)p * sizeof *split);
      *have = 1;
      return 0;
    }
    /* The split at these speeds is computed already: the plan reuses it. */
    memcpy(split, now, (size_t)p * sizeof *split);
    *have = 1;
  }
  for (int k = 0; k < p; k++)
    ce->w[ids[k]].held = speed[k];
  return 0;
}

double
sw_cengine_link(const sw_cengine *ce, int id)
{
  return id >= 0 && id < ce->nworkers ? sw__cengine_link(&ce->w[id]) : 0.0;
}

uint64_t
sw_cengine_shares_held(const sw_cengine *ce)
{
  return ce->shares_held;
}
