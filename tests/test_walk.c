/* test_walk.c: the compositing walk (composite_int.h: rows, runs and
 * open pixels taken together) against the walk it replaced, kept here as
 * ref_block: one run at a time, each tested against the open-pixel words.
 * Every kernel this CPU runs must give that walk's image and opacity bit
 * for bit, and its sample, composite and termination counts, over volumes
 * of many short runs, early termination strong and off (then the runs'
 * pixels too), one pixel per voxel or more, colour, shading, slabs, clip
 * planes, and layer and row ranges (the cluster's partial renders). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "composite_int.h"
#include "sw_frame.h"
#include "sw_renderer.h"
#include "sw_rowext.h"
#include "sw_test.h"

/* ---- The walk before issue 13's item 3, with the scalar kernel. ---- */

static void
ref_block(const sw_composite_job *job, long v0, int nv, float *C0,
                    sw_composite_scratch *scr, sw_composite_stats *st,
                    const int CH, const int SHADE, const int DEPTH)
{
  const sw_factor *f = job->f;
  const sw_encoding *e = job->enc;
  const uint32_t W = (uint32_t)f->width;
  const size_t nw = ((size_t)W + 63) / 64;   /* bitmap words per scanline */
  const long layers = (long)e->layers;
  const size_t nj = f->n[1];
  const long ni = (long)f->n[0];
  const double S0 = f->scale[0];
  const int nsub = DEPTH == 1 ? 1 : job->substeps;
  const int unit = S0 == 1.0;            /* one intermediate pixel per voxel */
  const int unit_j = f->scale[1] == 1.0;
  uint64_t run_pixels = 0;
  int open_rows = nv;                    /* scanlines with a ray still open */
  long nopen[SW_COMPOSITE_BLOCK];        /* open pixels of each scanline */
  long wlo[SW_COMPOSITE_BLOCK], whi[SW_COMPOSITE_BLOCK];   /* words that may have one */
  uint64_t *bm = (uint64_t *)(void *)scr->next;

  for (int b = 0; b < nv; b++) {
    uint64_t *open = bm + (size_t)b * nw;
    for (size_t w = 0; w < nw; w++)
      open[w] = ~(uint64_t)0;
    if (W & 63u)
      open[nw - 1] = sw__bits(0, (W & 63u) - 1);
    nopen[b] = (long)W;
    wlo[b] = 0;
    whi[b] = (long)nw - 1;
  }
  memset(scr->alpha, 0, (size_t)nv * W * sizeof *scr->alpha);
  memset(C0, 0, (size_t)nv * W * (size_t)CH * sizeof *C0);

  sw__span s;
  memset(&s, 0, sizeof s);
  s.tscale = job->tscale;
  s.stop = job->stop_alpha;
  s.eye = job->eye;
  s.unit = unit;
  const long lo = (long)job->layer_lo, hi = job->layer_hi ? (long)job->layer_hi : layers;
  const long rlo = (long)job->row_lo, rhi = job->row_hi ? (long)job->row_hi : (long)nj;
  for (long li = 0; li < layers && open_rows > 0; li++) {
    const long k = f->k_step > 0 ? li : layers - 1 - li;
    if (k < lo || k >= hi)
      continue;
    const sw_slice_place *p = &job->place[k];
    const int last = li == layers - 1;
    const int nsamp = nsub + (DEPTH == 2 && last);
    for (int m = 0; m < nsamp; m++) {
      /* Position in the slab, 0 at slice k, 1 at slice k+1, in ray order. */
      const double fk = DEPTH == 1 ? 0.0
                        : (f->k_step > 0 ? (double)m / nsub : 1.0 - (double)m / nsub);
      const int end = DEPTH == 1 ? (k == 0 || k == layers - 1)
                                 : ((li == 0 && m == 0) || (last && m == nsub));
      s.tab = end ? job->tab_half : job->tab_full;
      const double o0 = p->o[0] + fk * f->sh[0], o1 = p->o[1] + fk * f->sh[1];
      s.o0 = o0;
      s.inv0 = p->inv[0];
      s.wk = (float)fk;
      /* With one pixel per voxel every pixel of this sample plane has the
       * same cell offset and weight. */
      if (unit) {
        s.ubase = (long)(o0 + SW_FACTOR_SNAP + 1e6) - 1000000;
        double wd = o0 - (double)s.ubase;
        s.uw = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
      }
      /* With one pixel per voxel along j too, the rows of this plane are
       * v + rbase with one weight. */
      long rbase = 0;
      double rw = 0.0;
      if (unit_j) {
        rbase = (long)(o1 + SW_FACTOR_SNAP + 1e6) - 1000000;
        rw = o1 - (double)rbase;
      }
      for (int b = 0; b < nv; b++) {
        if (nopen[b] == 0)
          continue;   /* every ray of this scanline has terminated */
        const long v = v0 + b;
        /* Cell row r and its weight; r = nj-1 is the doubled last row,
         * valid only exactly on that row (the box is closed). */
        long r;
        double wjd;
        if (unit_j) {
          r = v + rbase;
          wjd = rw;
        } else {
          double y = (double)v * p->inv[1] + o1;
          r = (long)(y + SW_FACTOR_SNAP + 1.0) - 1;
          wjd = y - (double)r;
        }
        if (r < 0 || r > (long)nj - 1 || (r == (long)nj - 1 && wjd > SW_FACTOR_SNAP))
          continue;
        if (r < rlo || r >= rhi)
          continue;
        const sw_enc_row *er = &e->rows[(size_t)k * nj + (size_t)r];
        if (er->nruns == 0)
          continue;
        /* Clip planes narrow the scanline to one interval of pixels. */
        long cla = 0, clb = (long)W - 1;
        if (job->nclip > 0 && !sw_composite_clip_span(job, v, (double)k + fk, (long)W, &cla, &clb))
          continue;
        s.wj = wjd > 0.0 ? (float)wjd : 0.0f;
        s.C = C0 + (size_t)b * W * (size_t)CH;
        s.A = scr->alpha + (size_t)b * W;
        s.open = bm + (size_t)b * nw;
        const float wj = s.wj, wk = s.wk;
        s.gw[0] = DEPTH == 1 ? 1.0f - wj : (1.0f - wk) * (1.0f - wj);
        s.gw[1] = DEPTH == 1 ? wj : (1.0f - wk) * wj;
        s.gw[2] = wk * (1.0f - wj);
        s.gw[3] = wk * wj;
        /* Pixels outside the words that still have an open one are done. */
        const long plo = wlo[b] * 64, phi = whi[b] * 64 + 63;
        const uint64_t opaque0 = s.opaque;
        const sw_run *run = er->runs;
        const sw_run *run_end = run + er->nruns;
        size_t colx = 0;
        for (; run < run_end; colx += run->len + 1, run++) {
          const long c0 = run->start;
          long c1 = (long)run->start + (long)run->len - 1;
          if (c1 > ni - 1)
            c1 = ni - 1;
          /* Pixels whose position falls in cells c0..c1 (closed at the last sample). */
          long ua, ub;
          if (unit) {
            ua = c0 - s.ubase;
            ub = c1 - s.ubase - (c1 == ni - 1 && s.uw > 0.0f);
          } else {
            ua = sw__ceil(((double)c0 - SW_FACTOR_SNAP - o0) * S0);
            ub = c1 == ni - 1 ? sw__floor(((double)c1 + SW_FACTOR_SNAP - o0) * S0)
                              : sw__ceil(((double)c1 + 1.0 - SW_FACTOR_SNAP - o0) * S0) - 1;
          }
          if (ua < cla)
            ua = cla;
          if (ub > clb)
            ub = clb;
          if (ua > ub)
            continue;
          run_pixels += (uint64_t)(ub - ua) + 1;
          /* Runs go left to right: one past the last open word ends the row. */
          if (ua > phi)
            break;
          if (ub < plo)
            continue;
          ua = ua < plo ? plo : ua;
          ub = ub > phi ? phi : ub;
          /* Most runs are short: one word tells when all their rays are done. */
          if (ua >> 6 == ub >> 6 &&
              (s.open[ua >> 6] & sw__bits((unsigned)(ua & 63), (unsigned)(ub & 63))) == 0)
            continue;
          sw__span_cols(&s, er, (uint32_t)(run - er->runs), colx, SHADE, DEPTH);
          s.c0 = c0;
          s.c1 = c1;
          sw__span_scalar(&s, ua, ub, CH, SHADE, DEPTH);
        }
        const long closed = (long)(s.opaque - opaque0);
        if (closed > 0) {
          nopen[b] -= closed;
          if (nopen[b] == 0) {
            open_rows--;
          } else {
            const uint64_t *open = s.open;
            while (open[wlo[b]] == 0)
              wlo[b]++;
            while (open[whi[b]] == 0)
              whi[b]--;
          }
        }
      }
    }
  }
  st->run_pixels += run_pixels;
  st->samples += s.samples;
  st->composited += s.composited;
  st->opaque_rays += s.opaque;
}

static void
ref_rows(const sw_composite_job *job, int v0, int v1, float *inter, float *alpha,
         sw_composite_scratch *scratch, sw_composite_stats *st)
{
  const size_t W = (size_t)job->f->width;
  const size_t row_floats = W * (size_t)job->channels;
  const int CH = job->channels, SH = job->shade != 0, D = job->enc->depth;
  for (int v = v0; v < v1; v += SW_COMPOSITE_BLOCK) {
    int nv = v1 - v < SW_COMPOSITE_BLOCK ? v1 - v : SW_COMPOSITE_BLOCK;
    float *C = inter + (size_t)v * row_floats;
    if (CH == 1 && !SH && D == 1)
      ref_block(job, v, nv, C, scratch, st, 1, 0, 1);
    else if (CH == 1 && !SH)
      ref_block(job, v, nv, C, scratch, st, 1, 0, 2);
    else if (CH == 1 && D == 1)
      ref_block(job, v, nv, C, scratch, st, 1, 1, 1);
    else if (CH == 1)
      ref_block(job, v, nv, C, scratch, st, 1, 1, 2);
    else if (!SH && D == 1)
      ref_block(job, v, nv, C, scratch, st, 3, 0, 1);
    else if (!SH)
      ref_block(job, v, nv, C, scratch, st, 3, 0, 2);
    else if (D == 1)
      ref_block(job, v, nv, C, scratch, st, 3, 1, 1);
    else
      ref_block(job, v, nv, C, scratch, st, 3, 1, 2);
    memcpy(alpha + (size_t)v * W, scratch->alpha, (size_t)nv * W * sizeof *alpha);
  }
}

/* ---- Scenes ---- */

static uint32_t
rnd(uint32_t *s)
{
  *s ^= *s << 13;
  *s ^= *s >> 17;
  *s ^= *s << 5;
  return *s;
}

/* A uint8 volume of blobs and scattered single voxels over an empty
 * background: rows of many short runs with gaps, surfaces that close rays
 * and holes that keep them open. */
static sw_volume *
speckled(size_t nx, size_t ny, size_t nz, uint32_t seed)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  if (sw_volume_create(&v, nx, ny, nz, SW_TYPE_UINT8, &d) != 0)
    fail_msg("volume: %s", d.msg);
  uint8_t *p = v->data;
  for (size_t k = 0; k < nz; k++)
    for (size_t j = 0; j < ny; j++)
      for (size_t i = 0; i < nx; i++) {
        double x = (double)i / (double)nx - 0.5, y = (double)j / (double)ny - 0.5,
               z = (double)k / (double)nz - 0.5;
        double r2 = x * x + y * y + z * z;
        uint32_t h = rnd(&seed);
        int val = 0;
        if (r2 < 0.16 && r2 > 0.09 && (h & 3u) != 0)
          val = 150 + (int)(h >> 28);   /* a shell with holes */
        else if (r2 < 0.04)
          val = 60 + (int)((h >> 8) & 63u);   /* a soft core */
        else if ((h & 31u) == 0)
          val = 255;   /* specks */
        p[i + nx * (j + ny * k)] = (uint8_t)val;
      }
  if (sw_volume_update_range(v, &d) != 0)
    fail_msg("range: %s", d.msg);
  return v;
}

typedef struct {
  const char *name;
  int shade, substeps;
  double supersample, stop;
  int clip, partial;
} how;

static const double VIEWS[][2] = { { 0, 0 },     { 30, 20 },  { 90, 0 },   { 135, -40 },
                                   { 200, 60 },  { 44.999, 0 }, { 300, 80 }, { 250, -10 } };

/* Every kernel's frame of each view against ref_rows; returns the
 * comparisons made. */
static int
check_scene(sw_volume *vol, const sw_tf *tf, how h, int size)
{
  sw_diag d = { "" };
  sw_renderer *r = NULL;
  sw_render_opts o = { .stop_alpha = h.stop > 1.0 ? 1.0 : h.stop, .shade = h.shade,
                       .substeps = h.substeps };
  if (sw_renderer_create(&r, vol, tf, &o, &d) != 0)
    fail_msg("renderer: %s", d.msg);
  const int depth = sw_renderer_depth(r);
  sw_frame_scene sc = {
    .dims = { vol->dims[0], vol->dims[1], vol->dims[2] },
    .spacing = { vol->spacing[0], vol->spacing[1], vol->spacing[2] },
    .cls = sw_renderer_classifier(r), .depth = depth, .substeps = h.substeps ? h.substeps : 1,
    .shade = h.shade, .supersample = h.supersample, .stop_alpha = 1.0,
  };
  if (h.clip) {
    /* Two planes through the middle, at angles to every axis. */
    sc.nclip = 2;
    const double c[2][4] = { { 0.6, -0.3, 0.74, 0.05 * (double)vol->dims[0] },
                             { -0.2, 0.9, 0.4, 0.1 * (double)vol->dims[1] } };
    memcpy(sc.clip, c, sizeof c);
  }
  sw_encoding *enc[3] = { NULL, NULL, NULL };
  sw_rowext *ext[3] = { NULL, NULL, NULL };
  const sw_composite_isa was = sw_composite_isa_get();
  int n = 0;
  for (size_t i = 0; i < sizeof VIEWS / sizeof VIEWS[0]; i++) {
    sw_view view = { VIEWS[i][0], VIEWS[i][1], size, size - 7, 1.0 };
    sw_frame fr;
    sw_frame_init(&fr);
    if (sw_frame_begin(&fr, &sc, &view, &d) != 0)
      fail_msg("frame: %s", d.msg);
    const int axis = fr.f.axis;
    if (enc[axis] == NULL &&
        sw_encoding_build(&enc[axis], vol, sc.cls, axis, depth, h.shade, &d) != 0)
      fail_msg("encode: %s", d.msg);
    if (ext[axis] == NULL && sw_rowext_build(&ext[axis], enc[axis], &d) != 0)
      fail_msg("rowext: %s", d.msg);
    if (sw_frame_prepare(&fr, &sc, enc[axis], &d) != 0)
      fail_msg("prepare: %s", d.msg);
    sw_composite_job job = fr.job;
    job.stop_alpha = (float)h.stop;
    if (h.partial) {
      /* A middle band of layers, or of rows on odd views. */
      if (i & 1) {
        job.row_lo = job.f->n[1] / 4;
        job.row_hi = job.f->n[1] - job.f->n[1] / 3;
      } else {
        job.layer_lo = job.enc->layers / 3;
        job.layer_hi = job.enc->layers - job.enc->layers / 4;
      }
    }
    const size_t W = (size_t)fr.f.width, H = (size_t)fr.f.height;
    const size_t nf = W * H * (size_t)sc.cls->channels;
    float *refC = malloc(nf * sizeof(float)), *refA = malloc(W * H * sizeof(float));
    float *C = malloc(nf * sizeof(float)), *A = malloc(W * H * sizeof(float));
    sw_composite_scratch scr = { malloc(SW_COMPOSITE_BLOCK * W * sizeof(float)),
                                 malloc(SW_COMPOSITE_BLOCK * (W + 1) * sizeof(uint32_t)) };
    assert_true(refC && refA && C && A && scr.alpha && scr.next);
    sw_composite_stats rs = { 0, 0, 0, 0 };
    ref_rows(&job, 0, (int)H, refC, refA, &scr, &rs);
    assert_true(rs.samples > 0);
    /* Each kernel with the rows' index and without it (a cluster
     * worker's encoding has none). */
    for (int run = 0; run < 2 * SW_COMPOSITE_ISA_LAST; run++) {
      const int isa = run / 2;
      if (!sw_composite_isa_available(isa))
        continue;
      job.ext = run & 1 ? ext[axis] : NULL;
      assert_int_equal(sw_composite_isa_set(isa), 0);
      sw_composite_stats st = { 0, 0, 0, 0 };
      /* Two calls (a strip split at an odd scanline), as threads split. */
      const int mid = (int)H / 2 + 3;
      sw_composite_rows(&job, 0, mid, C, A, &scr, &st);
      sw_composite_rows(&job, mid, (int)H, C, A, &scr, &st);
      if (memcmp(C, refC, nf * sizeof *C) != 0 || memcmp(A, refA, W * H * sizeof *A) != 0)
        fail_msg("%s, view %g/%g, %s%s: the image differs from the old walk's", h.name,
                 view.azimuth, view.elevation, sw_composite_isa_name(isa),
                 job.ext ? ", indexed" : "");
      if (st.samples != rs.samples || st.composited != rs.composited ||
          st.opaque_rays != rs.opaque_rays)
        fail_msg("%s, view %g/%g, %s: samples %llu/%llu, composited %llu/%llu, opaque %llu/%llu",
                 h.name, view.azimuth, view.elevation, sw_composite_isa_name(isa),
                 (unsigned long long)st.samples, (unsigned long long)rs.samples,
                 (unsigned long long)st.composited, (unsigned long long)rs.composited,
                 (unsigned long long)st.opaque_rays, (unsigned long long)rs.opaque_rays);
      /* Without termination every run is reached: its pixels are counted
       * as they were (sw_partition_costs' measure). */
      if (h.stop > 1.0 && st.run_pixels != rs.run_pixels)
        fail_msg("%s, view %g/%g: run pixels %llu, not %llu", h.name, view.azimuth,
                 view.elevation, (unsigned long long)st.run_pixels,
                 (unsigned long long)rs.run_pixels);
      if (h.stop <= 1.0)
        assert_true(st.run_pixels <= rs.run_pixels);
      n++;
    }
    free(refC);
    free(refA);
    free(C);
    free(A);
    free(scr.alpha);
    free(scr.next);
    sw_frame_destroy(&fr);
  }
  assert_int_equal(sw_composite_isa_set(was), 0);
  for (int a = 0; a < 3; a++) {
    sw_encoding_free(enc[a]);
    sw_rowext_free(ext[a]);
  }
  sw_renderer_free(r);
  return n;
}

static const how HOWS[] = {
  { "plain", 0, 1, 1.0, 0.995, 0, 0 },
  { "strong termination", 0, 1, 1.0, 0.3, 0, 0 },
  { "no termination", 0, 1, 1.0, 2.0, 0, 0 },
  { "shaded", 1, 1, 1.0, 0.95, 0, 0 },
  { "supersampled", 0, 1, 1.5, 0.9, 0, 0 },
  { "supersampled, shaded", 1, 1, 2.0, 0.995, 0, 0 },
  { "slabs", 0, 3, 1.0, 0.9, 0, 0 },
  { "slabs, shaded", 1, 2, 1.0, 0.995, 0, 0 },
  { "clipped", 0, 1, 1.0, 0.95, 1, 0 },
  { "clipped, shaded, no termination", 1, 1, 1.0, 2.0, 1, 0 },
  { "partial", 0, 1, 1.0, 0.995, 0, 1 },
  { "partial, slabs, no termination", 0, 2, 1.0, 2.0, 0, 1 },
};

static void
test_gray(void **state)
{
  (void)state;
  sw_volume *vol = speckled(41, 36, 30, 12345u);
  sw_tf *tf = sw_test_tf("0 0 0\n40 0 0\n120 0.4 0.7\n255 0.9 1\n");
  int n = 0;
  for (size_t i = 0; i < sizeof HOWS / sizeof HOWS[0]; i++)
    n += check_scene(vol, tf, HOWS[i], 75);
  assert_true(n >= (int)(sizeof HOWS / sizeof HOWS[0]) * 8);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Anisotropic spacing (pixels per voxel other than 1 on some axes) and
 * colour. */
static void
test_colour_anisotropic(void **state)
{
  (void)state;
  sw_volume *vol = speckled(33, 40, 21, 777u);
  vol->spacing[2] = 2.0;
  vol->spacing[0] = 1.3;
  sw_tf *tf = sw_test_tf("0 0 0 0 1\n50 0 0.2 0.1 0\n120 0.3 1 0.5 0\n200 0.7 1 0.8 0.6\n255 1 1 1 1\n");
  for (size_t i = 0; i < sizeof HOWS / sizeof HOWS[0]; i += 1)
    check_scene(vol, tf, HOWS[i], 67);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Slices coarser than their pixels (CT's 1:1:2 and the like): seen along
 * an in-slice axis, two scanlines read one cell row (a coarse j), or two
 * pixels of a scanline share a cell (a coarse i).  Gray and colour, shaded
 * and not, every kernel, against the walk one scanline and one pixel at a
 * time; a spacing that is not a whole ratio (1:2.5) too.  (A walk that
 * took such pairs of scanlines together was tried against it; README
 * "Issue 13: the walk", side13.) */
static void
test_coarse_pairs(void **state)
{
  (void)state;
  static const double spacings[][3] = { { 1, 1, 2 }, { 2, 1, 1 }, { 1, 2.5, 1 } };
  sw_volume *vol = speckled(37, 34, 23, 4242u);
  sw_tf *gray = sw_test_tf("0 0 0\n40 0 0\n120 0.4 0.7\n255 0.9 1\n");
  sw_tf *rgb = sw_test_tf("0 0 0 0 1\n50 0 0.2 0.1 0\n120 0.3 1 0.5 0\n255 1 1 1 1\n");
  static const how hows[] = {
    { "pairs", 0, 1, 1.0, 0.995, 0, 0 },
    { "pairs, strong termination", 0, 1, 1.0, 0.3, 0, 0 },
    { "pairs, no termination", 0, 1, 1.0, 2.0, 0, 0 },
    { "pairs, shaded", 1, 1, 1.0, 0.95, 0, 0 },
    { "pairs, shaded, supersampled", 1, 1, 1.5, 0.995, 0, 0 },
    { "pairs, slabs, shaded", 1, 2, 1.0, 0.995, 0, 0 },
    { "pairs, partial", 0, 1, 1.0, 0.995, 0, 1 },
  };
  int n = 0, coarse = 0;
  for (size_t i = 0; i < sizeof spacings / sizeof spacings[0]; i++) {
    memcpy(vol->spacing, spacings[i], sizeof vol->spacing);
    for (size_t h = 0; h < sizeof hows / sizeof hows[0]; h++) {
      n += check_scene(vol, gray, hows[h], 71);
      n += check_scene(vol, rgb, hows[h], 64);
    }
    /* Some of the views do see the slices edge on, two scanlines a row. */
    for (size_t v = 0; v < sizeof VIEWS / sizeof VIEWS[0]; v++) {
      sw_camera cam;
      sw_factor f;
      sw_diag d = { "" };
      sw_view view = { VIEWS[v][0], VIEWS[v][1], 71, 64, 1.0 };
      if (sw_camera_setup(&cam, &view, vol->dims, vol->spacing, &d) != 0 ||
          sw_factor_view(&f, &cam, vol->dims, vol->spacing, 1.0, &d) != 0)
        fail_msg("factor: %s", d.msg);
      coarse += f.scale[1] > 1.0;
    }
  }
  assert_true(n >= 3 * 7 * 2 * 8);
  assert_true(coarse >= 3);
  sw_tf_free(gray);
  sw_tf_free(rgb);
  sw_volume_free(vol);
}

/* Wide enough that scanlines span several bitmap words and rows many runs. */
static void
test_wide(void **state)
{
  (void)state;
  sw_volume *vol = speckled(150, 140, 40, 99u);
  sw_tf *tf = sw_test_tf("0 0 0\n100 0 0\n160 0.95 0.8\n255 1 1\n");
  check_scene(vol, tf, HOWS[0], 190);
  check_scene(vol, tf, HOWS[3], 190);
  check_scene(vol, tf, HOWS[8], 160);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* The rows' index against the rows themselves: every row's extent and
 * every layer's first and last non-empty row, empty layers included. */
static void
test_rowext(void **state)
{
  (void)state;
  sw_volume *vol = speckled(47, 38, 29, 4242u);
  /* Empty slabs at both ends of every axis: layers with no row at all. */
  uint8_t *p = vol->data;
  for (size_t k = 0; k < 29; k++)
    for (size_t j = 0; j < 38; j++)
      for (size_t i = 0; i < 47; i++)
        if (i < 3 || i > 40 || j < 4 || k < 2 || k > 25)
          p[i + 47 * (j + 38 * k)] = 0;
  sw_diag d = { "" };
  assert_int_equal(sw_volume_update_range(vol, &d), 0);
  sw_tf *tf = sw_test_tf("0 0 0\n40 0 0\n120 0.4 0.7\n255 0.9 1\n");
  sw_renderer *r = NULL;
  sw_render_opts o = { 0 };
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
  int empty_layers = 0;
  for (int axis = 0; axis < 3; axis++)
    for (int depth = 1; depth <= 2; depth++) {
      sw_encoding *e = NULL;
      sw_rowext *x = NULL;
      assert_int_equal(sw_encoding_build(&e, vol, sw_renderer_classifier(r), axis, depth, 0, &d), 0);
      assert_int_equal(sw_rowext_build(&x, e, &d), 0);
      const size_t nj = e->n[1];
      const long last = (long)e->n[0] - 1;
      for (size_t k = 0; k < e->layers; k++) {
        long lo = -1, hi = -1;
        for (size_t j = 0; j < nj; j++) {
          const sw_enc_row *er = &e->rows[k * nj + j];
          const sw_rowext_span s = x->row[k * nj + j];
          long c0 = 1, c1 = 0;
          if (er->nruns > 0) {
            const sw_run *b = &er->runs[er->nruns - 1];
            c0 = (long)er->runs[0].start;
            c1 = (long)b->start + (long)b->len - 1;
            c1 = c1 < last ? c1 : last;
          }
          if (c0 > c1) {
            assert_true(s.c0 > s.c1);
            continue;
          }
          assert_int_equal(s.c0, c0);
          assert_int_equal(s.c1, c1);
          lo = lo < 0 ? (long)j : lo;
          hi = (long)j;
        }
        if (lo < 0) {
          assert_true(x->layer[k].c0 > x->layer[k].c1);
          empty_layers++;
        } else {
          assert_int_equal(x->layer[k].c0, lo);
          assert_int_equal(x->layer[k].c1, hi);
        }
      }
      sw_rowext_free(x);
      sw_encoding_free(e);
    }
  assert_true(empty_layers > 0);
  sw_rowext_free(NULL);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_gray),
    cmocka_unit_test(test_colour_anisotropic),
    cmocka_unit_test(test_coarse_pairs),
    cmocka_unit_test(test_wide),
    cmocka_unit_test(test_rowext),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
