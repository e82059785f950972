/* cengine.c: the coordinator's side of a cluster frame (see sw_cengine.h). */
#include "cengine_int.h"
#include "sw_mip.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sw_now.h"
#include "sw_orient.h"

int
sw_cengine_create(sw_cengine **out, sw_renderer *r, sw_partition_method method,
                  const sw_cengine_opts *opts, sw_diag *diag)
{
  *out = NULL;
  if (method <= SW_PARTITION_UNKNOWN || method >= SW_PARTITION_LAST)
    return sw_diag_set(diag, SW_EINVAL, "cluster: unknown partition method %d", (int)method);
  sw_cengine *ce = calloc(1, sizeof *ce);
  if (ce == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  ce->r = r;
  ce->method = method;
  if (opts != NULL)
    ce->o = *opts;
  if (ce->o.row_cache == 0)
    ce->o.row_cache = SW_CENGINE_ROW_CACHE;
  ce->rowz.cap = ce->o.zrow_cache;
  ce->fr = &ce->slot[0];
  ce->depth = 1;
  for (int a = 0; a < 3; a++) {
    sw_cost_model_samples(&ce->cost[a]);
    ce->cost_units[a] = 1.0;
  }
  const char *env = getenv("SHEARWARP_COST");
  if (env != NULL && strcmp(env, "samples") == 0)
    ce->o.cost_samples = 1;
  env = getenv("SHEARWARP_FIXED");
  if (env != NULL && strcmp(env, "on") == 0)
    ce->o.fixed = 1;
  env = getenv("SHEARWARP_TAU");
  if (env != NULL && strcmp(env, "on") == 0)
    ce->o.tau = 1;
  *out = ce;
  return 0;
}

void
sw_cengine_free(sw_cengine *ce)
{
  if (ce == NULL)
    return;
  sw__cengine_cost_stop(ce);
  for (int i = 0; i < ce->nworkers; i++)
    sw_rowplan_forget(&ce->w[i].rows);
  for (int k = 0; k <= SW_CENGINE_MAX_DEPTH; k++) {
    sw__cframe *F = &ce->slot[k];
    free(F->place);
    free(F->cost);
    sw_planes_frame_free(&F->pf);
    free(F->inter);
    free(F->covered);
    free(F->rowin);
    free(F->warped);
    sw_image_free(F->img);
    for (int i = 0; i < F->strip_cap && F->strips; i++)
      free(F->strips[i].part);
    free(F->strips);
  }
  for (int a = 0; a < 3; a++)
    sw_planes_axis_free(&ce->pax[a]);
  free(ce->spans);
  free(ce->index);
  free(ce->dropped);
  free(ce->late);
  sw_rowz_free(&ce->rowz);
  free(ce);
}

int
sw_cengine_scene(const sw_cengine *ce, sw_msgbuf *out, sw_diag *diag)
{
  const sw_classifier *c = sw_renderer_classifier(ce->r);
  const sw_render_opts *o = sw_renderer_opts(ce->r);
  sw_msg_scene m;
  memset(&m, 0, sizeof m);
  sw_proto_scene_set_classifier(&m, c);
  const sw_volume *v = sw_renderer_volume(ce->r);
  for (int a = 0; a < 3; a++) {
    m.dims[a] = (uint32_t)v->dims[a];
    m.spacing[a] = v->spacing[a];
  }
  m.type = v->type;
  m.shade = o->shade;
  m.depth = sw_renderer_depth(ce->r);
  m.substeps = o->substeps;
  m.stop_alpha = o->stop_alpha;
  m.supersample = o->supersample;
  m.rotated = sw_orient_rotated(v);   /* clinical: the patient frame */
  sw_orient_rotation(v, m.rot);
  m.cropped = v->cropped;             /* clinical: a crop's placement */
  memcpy(m.crop_centre, v->crop_centre, sizeof m.crop_centre);
  m.crop_diag = v->crop_diag;
  m.mode = o->mode;                   /* MIP, MinIP (sw_mip.h) */
  m.nclip = v->nclip;                 /* clinical: clip planes */
  memcpy(m.clip, v->clip, sizeof m.clip);
  return sw_proto_encode_scene(out, 0, &m, diag);
}

int
sw_cengine_add_worker(sw_cengine *ce, double speed)
{
  int id = -1;
  for (int i = 0; i < ce->nworkers; i++)
    if (!ce->w[i].alive) {
      id = i;
      break;
    }
  if (id < 0) {
    if (ce->nworkers == SW_CENGINE_MAX_WORKERS)
      return SW_ETOOBIG;
    id = ce->nworkers++;
  }
  sw__cworker *w = &ce->w[id];
  sw_rowplan_forget(&w->rows);
  w->alive = 1;
  w->can_swap = 0;
  w->link = 0.0;
  sw__cengine_link_reset(ce, id);
  sw_cengine_set_speed(ce, id, speed);
  return id;
}

int
sw_cengine_alive(const sw_cengine *ce)
{
  int n = 0;
  for (int i = 0; i < ce->nworkers; i++)
    n += ce->w[i].alive;
  return n;
}

/* Appends a strip (zeroed partial fields). */
sw__strip *
sw__cengine_add_strip(sw_cengine *ce, int v0, int v1, int owner)
{
  if (ce->fr->nstrips == ce->fr->strip_cap) {
    size_t old = (size_t)ce->fr->strip_cap, cap = old;
    if (sw_grow((void **)&ce->fr->strips, &cap, old ? 2 * old : 64, sizeof *ce->fr->strips))
      return NULL;
    memset(ce->fr->strips + old, 0, (cap - old) * sizeof *ce->fr->strips);
    ce->fr->strip_cap = (int)cap;
  }
  sw__strip *st = &ce->fr->strips[ce->fr->nstrips++];
  float *keep = st->part;   /* buffers are kept for reuse */
  size_t keep_cap = st->part_cap;
  memset(st, 0, sizeof *st);
  st->part = keep;
  st->part_cap = keep_cap;
  st->v0 = v0;
  st->v1 = v1;
  st->owner = owner;
  ce->fr->remaining++;
  return st;
}

/* Splits scanlines [v0, v1) over the live workers other than exclude (their
 * ids in order) by the engine's method, appending one strip per worker that
 * gets scanlines. */
static int
sw__plan(sw_cengine *ce, int v0, int v1, int exclude, sw_diag *diag)
{
  int ids[SW_CENGINE_MAX_WORKERS], p = 0;
  double speed[SW_CENGINE_MAX_WORKERS];
  double known = 0.0;
  int nknown = 0;
  for (int i = 0; i < ce->nworkers; i++)
    if (ce->w[i].alive && i != exclude && ce->w[i].speed > 0) {
      known += ce->w[i].speed;
      nknown++;
    }
  for (int i = 0; i < ce->nworkers; i++) {
    if (!ce->w[i].alive || i == exclude)
      continue;
    ids[p] = i;
    /* A worker not yet measured counts as the mean of the others. */
    speed[p] = ce->w[i].speed > 0 ? ce->w[i].speed : (nknown ? known / nknown : 1.0);
    p++;
  }
  if (p == 0)
    return 0;
  sw_strip parts[SW_CENGINE_MAX_WORKERS];
  int n = v1 - v0, err, have = 0;
  /* Weighted: the weights of equal finishing times, the shares held
   * while moving them gains less than it costs (sw__cengine_weigh). */
  double weight[SW_CENGINE_MAX_WORKERS];
  if (ce->method != SW_PARTITION_WEIGHTED)
    memcpy(weight, speed, (size_t)p * sizeof *weight);
  else if ((err = sw__cengine_weigh(ce, ids, speed, p, v0, v1,
                                    v0 == 0 && v1 == ce->fr->f.height && exclude < 0, weight,
                                    parts, &have, diag)) != 0)
    return err;
  if (have)
    err = 0;   /* the dead band split these scanlines at these speeds */
  else if (ce->method == SW_PARTITION_M3)
    err = sw_partition_equal(parts, p, n);
  else
    err = sw_planes_weighted(parts, p, &ce->fr->pf, v0, v1,
                             ce->method == SW_PARTITION_M4 ? NULL : weight);
  if (err)
    return sw_diag_set(diag, err, "cluster: partitioning %d scanlines over %d workers failed", n, p);
  for (int k = 0; k < p; k++) {
    if (parts[k].v1 <= parts[k].v0)
      continue;
    if (sw__cengine_add_strip(ce, v0 + parts[k].v0, v0 + parts[k].v1, ids[k]) == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  }
  return 0;
}


/* One worker is alive, and its link is this machine's (sw_cengine_set_link
 * INFINITY: loopback). */
static int
sw__lone_local(const sw_cengine *ce)
{
  int n = 0, local = 0;
  for (int i = 0; i < ce->nworkers; i++)
    if (ce->w[i].alive) {
      n++;
      local = isinf(ce->w[i].link);
    }
  return n == 1 && local;
}

static int
sw__begin(sw_cengine *ce, const sw_view *view, uint32_t frame_id, sw_diag *diag)
{
  const sw_volume *v = sw_renderer_volume(ce->r);
  size_t maxdim = v->dims[0] > v->dims[1] ? v->dims[0] : v->dims[1];
  maxdim = maxdim > v->dims[2] ? maxdim : v->dims[2];
  maxdim = maxdim < 2 ? 2 : maxdim;
  if (sw_grow((void **)&ce->fr->place, &ce->fr->place_cap, maxdim, sizeof *ce->fr->place))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  int err = sw_renderer_factor(ce->r, view, &ce->fr->f, ce->fr->place, diag);
  if (err)
    return err;
  if ((err = sw_renderer_encoding(ce->r, ce->fr->f.axis, &ce->fr->enc, diag)) != 0)
    return err;
  ce->encs[ce->fr->f.axis] = ce->fr->enc;
  ce->fr->stamp = ++ce->frames;
  sw__cengine_speeds_for(ce, ce->fr->f.axis);
  int ch = sw_renderer_classifier(ce->r)->channels;
  size_t inter_n = (size_t)ce->fr->f.width * (size_t)ce->fr->f.height * (size_t)ch;
  if (sw_grow((void **)&ce->fr->inter, &ce->fr->inter_cap, inter_n, sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory for a %dx%d image",
                       ce->fr->f.width, ce->fr->f.height);
  /* The partials are composited onto an empty image; a sheared frame's
   * strips cover every scanline and each is copied whole before anything
   * reads it, so that clearing (2 MiB a bonsai frame) is not needed. */
  if (sw__cengine_partial(ce))
    memset(ce->fr->inter, 0, inter_n * sizeof(float));
  size_t nr = ce->fr->enc->nrows;
  if (nr > ce->need_cap) {
    size_t cap = 0;
    int bad = sw_grow((void **)&ce->index, &cap, nr, sizeof(uint32_t));
    cap = 0;
    bad |= sw_grow((void **)&ce->dropped, &cap, nr, sizeof(uint32_t));
    if (bad)
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    ce->need_cap = nr;
  }
  /* The axis's prefix sums once (again if its encoding was rebuilt), then
   * the frame's planes: what a frame costs to plan from here is per layer
   * and per strip, not per row (sw_planes.h). */
  const int axis = ce->fr->f.axis, substeps = sw_renderer_opts(ce->r)->substeps;
  const int first = ce->pax[axis].enc != ce->fr->enc;
  if (first) {
    if ((err = sw_planes_axis_build(&ce->pax[axis], ce->fr->enc, diag)) != 0)
      return err;
    /* Weighted strips are balanced in time: their cost is fitted to it
     * (cengine_cost.c) once per encoding, in a thread of its own from its
     * second frame on, samples until it lands. */
    sw__cengine_cost_reset(ce, axis);
  }
  sw__cengine_cost_frame(ce, view, axis, ce->fr->enc, first);
  ce->fr->cost_units = ce->cost_units[axis];
  const double *fixed = NULL;
  if (ce->method == SW_PARTITION_M4) {
    if (sw_grow((void **)&ce->fr->cost, &ce->fr->cost_cap, (size_t)ce->fr->f.height,
                sizeof(double)))
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    sw_partition_footprint(ce->fr->enc, &ce->fr->f, ce->fr->place, substeps,
                           SW_FOOTPRINT_DENSITY, ce->fr->cost);
    fixed = ce->fr->cost;
  }
  if ((err = sw_planes_frame_set(&ce->fr->pf, &ce->pax[axis], &ce->fr->f, ce->fr->place,
                                 substeps, fixed, &ce->cost[axis], diag)) != 0)
    return err;
  ce->fr->frame_id = frame_id;
  ce->fr->view = *view;
  sw__cengine_tau_plan(ce);
  ce->fr->nstrips = 0;
  ce->fr->remaining = 0;
  ce->fr->active = 1;
  ce->fr->orphan = 0;
  ce->fr->swapping = 0;
  ce->fr->warp_ready = 0;
  ce->fr->warp_ms = 0.0;
  ce->fr->bands = 0;
  if (!sw__cengine_partial(ce)) {
    if (sw_grow((void **)&ce->fr->covered, &ce->fr->covered_cap, (size_t)ce->fr->f.height, 1))
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    memset(ce->fr->covered, 0, (size_t)ce->fr->f.height);
    /* Auto: bands when the final image is no larger than the
     * intermediate one, unless the one worker left is on this machine: it
     * would do the whole warp on the frame's critical path while the
     * coordinator's core waits (cthead 256^2: its CPU a frame 1.04-1.08x
     * the serial one's with bands, 0.92-1.03x without, README issue 12
     * loopback).  A remote one keeps its band, a tenth of a strip's bytes. */
    ce->fr->bands = ce->o.bands == SW_CENGINE_BANDS_AUTO
                    ? !sw__lone_local(ce) &&
                          (size_t)view->width * (size_t)view->height <=
                              (size_t)ce->fr->f.width * (size_t)ce->fr->f.height
                    : ce->o.bands != 0;
    if (ce->fr->bands && (err = sw__cengine_bands_begin(ce, diag)) != 0)
      return err;
    if (!ce->o.warp_late || ce->fr->bands) {
      sw_image *img = ce->fr->img;
      if (img != NULL && (img->width != view->width || img->height != view->height ||
                          img->channels != ch)) {
        sw_image_free(img);
        ce->fr->img = NULL;
      }
      if (ce->fr->img == NULL &&
          (err = sw_image_create(&ce->fr->img, view->width, view->height, ch, diag)) != 0)
        return err;
      /* The pixels that read no row are warped when the first strip
       * comes (or at the end), while the workers render, not before the
       * FRAMEs go. */
      ce->fr->warp_ready = 1;
      ce->fr->outside_done = 0;
    }
  }
  /* A binary swap holds every worker within its frame: only with no other
   * frame in flight. */
  return sw__cengine_partial(ce) ? sw__cengine_plan_partial(ce, ce->nflight == 0, diag)
                                 : sw__plan(ce, 0, ce->fr->f.height, -1, diag);
}

int
sw_cengine_begin(sw_cengine *ce, const sw_view *view, uint32_t frame_id, sw_diag *diag)
{
  if (ce->nflight == ce->depth) {
    if (ce->depth > 1)
      return sw_diag_set(diag, SW_EINVAL, "cluster: %d frames in flight already", ce->nflight);
    sw_cengine_abandon(ce);   /* depth 1: the new frame replaces it */
  }
  sw__cframe *F = NULL;
  for (int k = 0; k <= SW_CENGINE_MAX_DEPTH && F == NULL; k++)
    if (!ce->slot[k].active)
      F = &ce->slot[k];
  ce->fr = F;
  int err = sw__begin(ce, view, frame_id, diag);
  if (err) {
    F->active = 0;
    return err;
  }
  sw__cengine_note_plan(ce);
  ce->flight[ce->nflight++] = F;
  return 0;
}

/* The rows worker id's strips not yet sent read: one set of intervals (a
 * layer each) per strip, in ce->spans; returns how many sets. */
static int
sw__rows_wanted(sw_cengine *ce, int id, size_t *nsets, sw_diag *diag)
{
  const sw_encoding *e = ce->fr->enc;
  const size_t L = e->layers, nj = e->n[1];
  size_t n = 0;
  for (int i = 0; i < ce->fr->nstrips; i++) {
    const sw__strip *s = &ce->fr->strips[i];
    n += s->owner == id && !s->sent && !s->done;
  }
  *nsets = 0;
  if (sw_grow((void **)&ce->spans, &ce->spans_cap, (n ? n : 1) * L, sizeof *ce->spans))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  for (int i = 0; i < ce->fr->nstrips; i++) {
    const sw__strip *s = &ce->fr->strips[i];
    if (s->owner != id || s->sent || s->done)
      continue;
    sw_rowspan *span = ce->spans + *nsets * L;
    (*nsets)++;
    if (s->mode == SW_FRAME_SHEARED) {
      sw_planes_strip_rows(&ce->fr->pf, s->v0, s->v1, span);
      continue;
    }
    /* A partial reads every row of its layers (m1) or its cell rows of
     * every layer (m2). */
    for (size_t k = 0; k < L; k++) {
      int in = k >= (size_t)s->lo && k < (size_t)s->hi;
      span[k] = s->mode == SW_FRAME_ROWS ? (sw_rowspan){ (int32_t)s->lo, (int32_t)s->hi }
                : in                     ? (sw_rowspan){ 0, (int32_t)nj }
                                         : (sw_rowspan){ 0, 0 };
    }
  }
  return 0;
}

/* Worker id has strips of the selected frame not sent yet. */
static int
sw__unsent(const sw_cengine *ce, int id)
{
  for (int i = 0; i < ce->fr->nstrips; i++) {
    const sw__strip *s = &ce->fr->strips[i];
    if (s->owner == id && !s->sent && !s->done)
      return 1;
  }
  return 0;
}

/* Worker id's messages for the selected frame: none when it has no strip
 * of it left to send (a frame in flight already sent is not planned again). */
static int
sw__messages(sw_cengine *ce, int id, sw_msgbuf *out, sw_diag *diag)
{
  if (!sw__unsent(ce, id))
    return 0;
  size_t nsets = 0;
  int err = sw__rows_wanted(ce, id, &nsets, diag);
  if (err)
    return err;
  sw_rowplan_frame rf = {
    .encs = { ce->encs[0], ce->encs[1], ce->encs[2] }, .axis = ce->fr->f.axis, .want = ce->spans,
    .nwant = nsets, .pax = &ce->pax[ce->fr->f.axis],
    .stamp = ce->fr->stamp, .id = ce->fr->frame_id, .cache = ce->o.row_cache,
    .shade = sw_renderer_opts(ce->r)->shade, .index = ce->index, .dropped = ce->dropped,
    .z = &ce->rowz, .store = sw__cengine_store(ce, id),
    .emit = ce->o.emit, .emit_arg = ce->o.emit_arg, .emit_id = id, .emitted = &ce->emitted,
  };
  err = sw_rowplan_messages(&ce->w[id].rows, &rf, out, diag);
  if (err)
    return err;
  sw_strip_range ranges[64];
  uint32_t nranges = 0;
  /* A link faster than any compressor: raw bodies (no zlib stream). */
  const unsigned stored = sw_cengine_strips_stored(ce, id) ? SW_FRAME_RAW : 0u;
  for (int i = 0; i < ce->fr->nstrips; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->owner != id || s->sent || s->done)
      continue;
    if (s->mode != SW_FRAME_SHEARED) {
      /* One FRAME per partial: each has its own range. */
      sw_strip_range one = { (uint32_t)s->v0, (uint32_t)s->v1 };
      sw_msg_frame pm = { .view = ce->fr->view, .axis = ce->fr->f.axis, .mode = s->mode,
                          .lo = (uint32_t)s->lo, .hi = (uint32_t)s->hi,
                          .nstrips = 1, .strips = &one, .flags = stored };
      if (s->mode == SW_FRAME_SWAP) {
        /* The whole partial; the rounds leave the worker its region. */
        one = (sw_strip_range){ 0, (uint32_t)ce->fr->f.height };
        pm.nranks = (uint32_t)ce->fr->nranks;
        pm.ranks = ce->fr->ranks;
      }
      if ((err = sw_proto_encode_frame(out, ce->fr->frame_id, &pm, diag)) != 0)
        return err;
      s->sent = 1;
      s->seq = ++ce->seq;
      continue;
    }
    if (nranges == 64)
      break;   /* the rest go in the next call */
    ranges[nranges++] = (sw_strip_range){ (uint32_t)s->v0, (uint32_t)s->v1 };
    s->sent = 1;
  }
  /* A FRAME lists its strips in order: re-planned pieces of a lost worker's
   * strip may come after this worker's own. */
  for (uint32_t i = 1; i < nranges; i++)
    for (uint32_t j = i; j > 0 && ranges[j - 1].v0 > ranges[j].v0; j--) {
      sw_strip_range t = ranges[j];
      ranges[j] = ranges[j - 1];
      ranges[j - 1] = t;
    }
  /* A FRAME's strips must also be disjoint, and pieces re-issued from a
   * straggler may overlap this worker's own strips: such ranges go in
   * further FRAME messages (the worker answers each in turn). */
  uint32_t first = 0;
  while (first < nranges) {
    uint32_t end = first + 1;
    while (end < nranges && ranges[end].v0 >= ranges[end - 1].v1)
      end++;
    sw_msg_frame fm = { .view = ce->fr->view, .axis = ce->fr->f.axis, .nstrips = end - first,
                        .strips = ranges + first,
                        .flags = (ce->fr->bands ? SW_FRAME_BANDS : 0u) | stored };
    if ((err = sw_proto_encode_frame(out, ce->fr->frame_id, &fm, diag)) != 0)
      return err;
    first = end;
  }
  return 0;
}

int
sw_cengine_messages(sw_cengine *ce, int id, sw_msgbuf *out, size_t *bytes, sw_diag *diag)
{
  if (id < 0 || id >= ce->nworkers || !ce->w[id].alive)
    return 0;
  size_t n0 = out->n;
  ce->emitted = 0;   /* what opts.emit takes of out counts as appended */
  sw__cframe *keep = ce->fr;
  int err = 0;
  for (int k = 0; k < ce->nflight && !err; k++) {
    ce->fr = ce->flight[k];
    if ((err = sw__messages(ce, id, out, diag)) != 0)
      break;
    /* More than a FRAME's strips: the rest in the next call, so that the
     * worker still gets its frames in order. */
    if (sw__unsent(ce, id))
      break;
  }
  ce->fr = keep;
  if (bytes != NULL)
    *bytes += out->n + ce->emitted - n0;
  return err;
}

/* Plans the scanlines of [v0, v1) not merged yet (runs of them) over the
 * live workers other than exclude (-1: none excluded).  Returns the number
 * of scanlines planned, or an error (negative). */
static int
sw__plan_uncovered(sw_cengine *ce, int v0, int v1, int exclude, sw_diag *diag)
{
  int planned = 0;
  for (int v = v0; v < v1;) {
    if (ce->fr->covered[v]) {
      v++;
      continue;
    }
    int e = v;
    while (e < v1 && !ce->fr->covered[e])
      e++;
    int err = sw__plan(ce, v, e, exclude, diag);
    if (err)
      return err;
    planned += e - v;
    v = e;
  }
  return planned;
}

/* Sheared strips not done whose every scanline is merged are done now (a
 * copy that comes later is ignored; one not sent yet is never sent). */
void
sw__cengine_mark_covered(sw_cengine *ce)
{
  for (int i = 0; i < ce->fr->nstrips; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->done || s->mode != SW_FRAME_SHEARED)
      continue;
    int all = 1;
    for (int v = s->v0; v < s->v1 && all; v++)
      all = ce->fr->covered[v];
    if (all) {
      s->done = 1;
      ce->fr->remaining--;
    }
  }
}

static int sw__drop_in_frame(sw_cengine *ce, int id, sw_diag *diag);

/* Every scanline of the selected frame is in (partials: every partial). */
static int
sw__all_merged(const sw_cengine *ce)
{
  if (sw__cengine_partial(ce) || ce->fr->remaining > 0)
    return ce->fr->remaining == 0;
  for (int v = 0; v < ce->fr->f.height; v++)
    if (!ce->fr->covered[v])
      return 0;
  return 1;
}

int
sw_cengine_drop_worker(sw_cengine *ce, int id, sw_diag *diag)
{
  if (id < 0 || id >= ce->nworkers || !ce->w[id].alive)
    return 0;
  ce->w[id].alive = 0;
  sw_rowplan_forget(&ce->w[id].rows);
  sw__cframe *keep = ce->fr;
  int err = 0;
  for (int k = 0; k < ce->nflight && !err; k++) {
    ce->fr = ce->flight[k];
    err = sw__drop_in_frame(ce, id, diag);
    /* With the last worker gone, what it had not delivered has nobody to
     * render it: the caller renders the frame itself. */
    if (!err && sw_cengine_alive(ce) == 0 && !sw__all_merged(ce))
      ce->fr->orphan = 1;
  }
  ce->fr = keep;
  return err;
}

/* Worker id's unfinished strips of the selected frame, planned again. */
static int
sw__drop_in_frame(sw_cengine *ce, int id, sw_diag *diag)
{
  if (!ce->fr->active)
    return 0;
  if (ce->fr->swapping)
    return sw__cengine_swap_abandon(ce, diag);   /* its partners wait for it in vain */
  /* Its unfinished strips are planned again over the live workers. */
  int n = ce->fr->nstrips;
  for (int i = 0; i < n; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->owner != id || s->done)
      continue;
    if (s->mode != SW_FRAME_SHEARED) {
      /* A partial image goes whole to the fastest live worker. */
      int best = -1;
      for (int k = 0; k < ce->nworkers; k++)
        if (ce->w[k].alive && (best < 0 || ce->w[k].speed > ce->w[best].speed))
          best = k;
      s->owner = best;
      s->sent = 0;
      continue;
    }
    s->owner = -1;
    s->done = 1;   /* replaced by the strips planned below */
    ce->fr->remaining--;
    /* A re-issued strip's uncovered scanlines are out with others already
     * (and planned again when those are lost). */
    if (s->reissued || sw_cengine_alive(ce) == 0)
      continue;
    int v0 = s->v0, v1 = s->v1;
    int err = sw__plan_uncovered(ce, v0, v1, -1, diag);
    if (err < 0)
      return err;
  }
  return 0;
}

static int sw__reissue(sw_cengine *ce, int id, sw_diag *diag);

/* In the oldest frame in flight where it has work left: the frame the
 * others wait for. */
int
sw_cengine_reissue(sw_cengine *ce, int id, sw_diag *diag)
{
  sw__cframe *keep = ce->fr;
  int r = 0;
  for (int k = 0; k < ce->nflight && r == 0; k++) {
    ce->fr = ce->flight[k];
    r = sw__reissue(ce, id, diag);
  }
  ce->fr = r > 0 ? ce->fr : keep;
  return r;
}

static int
sw__reissue(sw_cengine *ce, int id, sw_diag *diag)
{
  if (!ce->fr->active || sw__cengine_partial(ce) || id < 0 || id >= ce->nworkers || !ce->w[id].alive)
    return 0;
  int others = 0;
  for (int k = 0; k < ce->nworkers; k++)
    others += ce->w[k].alive && k != id;
  if (others == 0)
    return 0;
  int n = ce->fr->nstrips, planned = 0;
  for (int i = 0; i < n; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->owner != id || s->done || s->reissued)
      continue;
    s->reissued = 1;   /* it stays id's too: whichever copy comes first is merged */
    int v0 = s->v0, v1 = s->v1;
    int r = sw__plan_uncovered(ce, v0, v1, id, diag);
    if (r < 0)
      return r;
    planned += r;
  }
  return planned;
}

int
sw_cengine_finish(sw_cengine *ce, sw_image **out, sw_diag *diag)
{
  if (sw_cengine_ready(ce) != 1)
    return sw_diag_set(diag, SW_EINVAL, "cluster: frame %u is not complete",
                       ce->nflight ? ce->flight[0]->frame_id : 0);
  ce->fr = sw__cengine_pop(ce);
  /* The frame's timings become each worker's next speed sample; the
   * strips that did not come back may still (sw_cengine_late_strip). */
  if (sw__cengine_keep_late(ce) != 0)
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  sw__cengine_fold_rates(ce);
  sw__cengine_tau_measure(ce);
  if (sw__cengine_partial(ce) && !ce->fr->swapping) {
    /* "over", front to back: the accumulated image is the front. */
    int ch = sw_renderer_classifier(ce->r)->channels;
    size_t W = (size_t)ce->fr->f.width, npix = W * (size_t)ce->fr->f.height;
    const int mode = sw_renderer_opts(ce->r)->mode;
    float *acc_a = calloc(npix, sizeof *acc_a);
    if (acc_a == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    /* A projection's partials carry each pixel's extreme code instead of
     * its opacity, and the better code wins (sw_mip.h): none yet. */
    if (mode != SW_MODE_COMPOSITE)
      for (size_t i = 0; i < npix; i++)
        acc_a[i] = SW_MIP_NONE;
    /* Positions may have gaps (a worker with an empty range has none), so
     * go up to the largest position, not the number of partials. */
    int last = -1;
    for (int i = 0; i < ce->fr->nstrips; i++)
      last = ce->fr->strips[i].order > last ? ce->fr->strips[i].order : last;
    for (int pos = 0; pos <= last; pos++) {
      for (int i = 0; i < ce->fr->nstrips; i++) {
        const sw__strip *s = &ce->fr->strips[i];
        if (s->order != pos || s->owner < 0 || s->part == NULL)
          continue;
        if (mode != SW_MODE_COMPOSITE) {
          const size_t px0 = (size_t)s->v0 * W;
          sw_mip_select_packed(mode, ce->fr->inter + px0 * (size_t)ch, acc_a + px0, s->part,
                               (size_t)(s->v1 - s->v0) * W, ch);
          continue;
        }
        for (int v = s->v0; v < s->v1; v++)
          for (size_t x = 0; x < W; x++) {
            size_t px = (size_t)v * W + x;
            const float *q = s->part + ((size_t)(v - s->v0) * W + x) * (size_t)(ch + 1);
            float t = 1.0f - acc_a[px];
            for (int c = 0; c < ch; c++)
              ce->fr->inter[px * (size_t)ch + (size_t)c] += t * q[c];
            acc_a[px] += t * q[ch];
          }
      }
    }
    free(acc_a);
  }
  if (ce->fr->warp_ready) {
    sw__cengine_warp_outside(ce);
    /* Every pixel was warped as its scanlines came: hand the image over,
     * and keep the caller's for a later frame. */
    sw_image *t = *out;
    *out = ce->fr->img;
    ce->fr->img = t;
    ce->fr->warp_ready = 0;
    return 0;
  }
  return sw_renderer_warp(ce->r, &ce->fr->view, &ce->fr->f, ce->fr->inter, out, diag);
}
