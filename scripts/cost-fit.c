/* cost-fit.c: what a block of scanlines costs to composite, against the
 * terms of sw_cost.h (samples, rows walked, runs, scanlines), fitted by
 * least squares on real scenes; and what deflating its strip costs.  The
 * thread's CPU time of each 8-scanline block, the least of REPS runs, so
 * a loaded machine disturbs it little (README, issue 11, "The strip
 * cost").  Build and run:
 *   cc -O2 -std=c11 -D_POSIX_C_SOURCE=200809L -Icommon/base -Icommon/data \
 *     -Icommon/render -Icommon/cluster -o build/cost-fit scripts/cost-fit.c \
 *     build/release/libshearwarp.a -luv -lz -lsodium -lm -pthread -lgdcmMSFF -lgdcmDSED \
 *     -lgdcmDICT -lgdcmIOD -lgdcmCommon -lnifti2 -lznz -lstdc++ -lturbojpeg
 *   build/cost-fit VOLUME|phantom:N TF SIZE SHADE [VIEWS [STOP [SUPERSAMPLE]]]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "sw_cost.h"
#include "sw_frame.h"
#include "sw_msgbuf.h"
#include "sw_partition.h"
#include "sw_proto.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"

static double
tcpu_ms(void)
{
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}
static sw_diag d;
#define CK(x) do { if ((x) != 0) { fprintf(stderr, "%s: %s\n", #x, d.msg); exit(1); } } while (0)
#define REPS 5

/* View i of n set up in fr; its per-scanline terms (malloc'd). */
static double *
view_frame(sw_frame *fr, const sw_frame_scene *sc, sw_renderer *r, int i, int n, int size)
{
  sw_view v = { 360.0 * i / n + 7.5, (i % 3) * 30.0 - 20.0, size, size, 1.0 };
  CK(sw_frame_begin(fr, sc, &v, &d));
  const sw_encoding *e;
  CK(sw_renderer_encoding(r, fr->f.axis, &e, &d));
  CK(sw_frame_prepare(fr, sc, e, &d));
  double *terms = malloc((size_t)SW_COST_TERMS * (size_t)fr->f.height * sizeof *terms);
  sw_partition_cost_terms(e, &fr->f, fr->place, sc->substeps, terms);
  return terms;
}

int
main(int argc, char **argv)
{
  if (argc < 5) {
    fprintf(stderr, "usage: cost-fit VOLUME TF SIZE SHADE [VIEWS [STOP [SUPERSAMPLE]]]\n");
    return 2;
  }
  const int size = atoi(argv[3]), shade = atoi(argv[4]);
  const int views = argc > 5 ? atoi(argv[5]) : 6;
  const double stop = argc > 6 ? atof(argv[6]) : 0.0, ss = argc > 7 ? atof(argv[7]) : 1.0;
  sw_volume *vol;
  sw_tf *tf;
  if (strncmp(argv[1], "phantom:", 8) == 0)
    CK(sw_volume_phantom(&vol, (size_t)atoi(argv[1] + 8), &d));
  else
    CK(sw_volume_load(&vol, argv[1], NULL, &d));
  CK(sw_tf_from_spec(&tf, argv[2], vol->vmin, vol->vmax, &d));
  sw_render_opts o = { .shade = shade, .threads = 1, .stop_alpha = stop, .supersample = ss };
  sw_renderer *r;
  CK(sw_renderer_create(&r, vol, tf, &o, &d));
  const sw_render_opts *ro = sw_renderer_opts(r);
  sw_frame_scene sc = {
    .dims = { vol->dims[0], vol->dims[1], vol->dims[2] },
    .spacing = { vol->spacing[0], vol->spacing[1], vol->spacing[2] },
    .cls = sw_renderer_classifier(r), .depth = sw_renderer_depth(r), .substeps = ro->substeps,
    .shade = ro->shade, .supersample = ro->supersample, .stop_alpha = ro->stop_alpha,
  };
  sw_frame fr;
  sw_frame_init(&fr);
  /* Per block: the terms, the composite ms, the deflate ms (level 1). */
  size_t nb = 0, cap = 0;
  double *X = NULL, *T = NULL, *Z = NULL;
  sw_msgbuf mb;
  sw_msgbuf_init(&mb);
  for (int i = 0; i < views; i++) {
    double *terms = view_frame(&fr, &sc, r, i, views, size);
    const int H = fr.f.height, W = fr.f.width, ch = sc.cls->channels;
    sw_composite_scratch scr;
    scr.alpha = malloc((size_t)SW_COMPOSITE_BLOCK * (size_t)W * sizeof(float));
    scr.next = malloc((size_t)SW_COMPOSITE_BLOCK * ((size_t)W + 1) * sizeof(uint32_t) + 8);
    double view_t = 0, view_s = 0;
    for (int v0 = 0; v0 < H; v0 += SW_COMPOSITE_BLOCK) {
      const int v1 = v0 + SW_COMPOSITE_BLOCK < H ? v0 + SW_COMPOSITE_BLOCK : H;
      double best = 1e30, zbest = 1e30;
      for (int k = 0; k < REPS; k++) {
        sw_composite_stats st;
        memset(&st, 0, sizeof st);
        double t0 = tcpu_ms();
        sw_composite_rows(&fr.job, v0, v1, fr.inter, NULL, &scr, &st);
        double t = tcpu_ms() - t0;
        best = t < best ? t : best;
        sw_msg_strip sm = { .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)W,
                            .channels = (uint32_t)ch, .render_ms = 1, .samples = 1,
                            .data = fr.inter + (size_t)v0 * (size_t)W * (size_t)ch };
        sw_msgbuf_clear(&mb);
        t0 = tcpu_ms();
        CK(sw_proto_encode_strip(&mb, 1, &sm, 1, &d));
        t = tcpu_ms() - t0;
        zbest = t < zbest ? t : zbest;
      }
      if (nb == cap) {
        cap = cap ? 2 * cap : 1024;
        X = realloc(X, cap * SW_COST_TERMS * sizeof *X);
        T = realloc(T, cap * sizeof *T);
        Z = realloc(Z, cap * sizeof *Z);
      }
      for (int t = 0; t < SW_COST_TERMS; t++) {
        double s = 0;
        for (int y = v0; y < v1; y++)
          s += terms[(size_t)t * (size_t)H + (size_t)y];
        X[nb * SW_COST_TERMS + (size_t)t] = s;
      }
      T[nb] = best;
      Z[nb] = zbest;
      view_t += best;
      view_s += X[nb * SW_COST_TERMS];
      nb++;
    }
    printf("view %d: axis %d, %dx%d, %.2f ms, %.0f samples (%.1f ns/sample)\n", i, fr.f.axis, W,
           H, view_t, view_s, view_s > 0 ? 1e6 * view_t / view_s : 0);
    free(terms);
    free(scr.alpha);
    free(scr.next);
  }
  /* Fit: ms against the terms; then in samples. */
  sw_cost_model m;
  double ns_sample = 0;
  CK(sw_cost_fit(&m, X, T, nb, &ns_sample, &d));
  printf("fit over %zu blocks: %.2f ns a sample; in samples: a row %.2f, a run %.2f, a "
         "scanline %.1f (quantized /%d: %lld %lld %lld)\n", nb, ns_sample * 1e6,
         (double)m.q[SW_COST_ROWS] / SW_COST_ONE, (double)m.q[SW_COST_RUNS] / SW_COST_ONE,
         (double)m.q[SW_COST_LINES] / SW_COST_ONE, SW_COST_ONE, (long long)m.q[SW_COST_ROWS],
         (long long)m.q[SW_COST_RUNS], (long long)m.q[SW_COST_LINES]);
  /* How well each predicts a block's time: relative error over blocks with
   * real work (the time per unit, spread), samples alone against the model. */
  double se_s = 0, se_m = 0, tot = 0, zt = 0, zpix = 0;
  double tsum = 0, ssum = 0, msum = 0;
  for (size_t b = 0; b < nb; b++) {
    tsum += T[b];
    ssum += X[b * SW_COST_TERMS];
    msum += sw_cost_model_eval(&m, X + b * SW_COST_TERMS);
    zt += Z[b];
    zpix += X[b * SW_COST_TERMS + SW_COST_LINES];
  }
  for (size_t b = 0; b < nb; b++) {
    double ps = X[b * SW_COST_TERMS] * tsum / ssum;
    double pm = sw_cost_model_eval(&m, X + b * SW_COST_TERMS) * tsum / msum;
    se_s += (ps - T[b]) * (ps - T[b]);
    se_m += (pm - T[b]) * (pm - T[b]);
    tot += T[b] * T[b];
  }
  printf("rms error over rms time: samples alone %.3f, the model %.3f\n",
         sqrt(se_s / tot), sqrt(se_m / tot));
  printf("deflate (level 1): %.3f ms a block, %.1f us a scanline = %.1f samples a scanline\n",
         zt / (double)nb, 1e3 * zt / zpix, zt / zpix / ns_sample);
  /* The check: two strips weighted for speeds 1 and 1/F (the second is
   * the image's far end, where the sparse strip is), by samples and by the
   * model; the second's time over the first's should be 1/F. */
  const double F[2] = { 2.0, 4.0 };
  for (int i = 0; i < views; i++) {
    double *terms = view_frame(&fr, &sc, r, i, views, size);
    const int H = fr.f.height, W = fr.f.width;
    double *cost = malloc((size_t)H * sizeof *cost);
    sw_composite_scratch scr;
    scr.alpha = malloc((size_t)SW_COMPOSITE_BLOCK * (size_t)W * sizeof(float));
    scr.next = malloc((size_t)SW_COMPOSITE_BLOCK * ((size_t)W + 1) * sizeof(uint32_t) + 8);
    printf("view %d:", i);
    for (int fi = 0; fi < 2; fi++)
      for (int mod = 0; mod < 2; mod++) {
        sw_cost_model mm;
        if (mod)
          mm = m;
        else
          sw_cost_model_samples(&mm);
        sw_cost_model_apply(&mm, terms, H, cost);
        const double speed[2] = { 1.0, 1.0 / F[fi] };
        sw_strip s[2];
        CK(sw_partition_weighted(s, 2, cost, H, speed));
        double t[2];
        for (int w = 0; w < 2; w++) {
          t[w] = 1e30;
          for (int k = 0; k < REPS; k++) {
            sw_composite_stats st;
            memset(&st, 0, sizeof st);
            double t0 = tcpu_ms();
            sw_composite_rows(&fr.job, s[w].v0, s[w].v1, fr.inter, NULL, &scr, &st);
            double dt = tcpu_ms() - t0;
            t[w] = dt < t[w] ? dt : t[w];
          }
        }
        printf("  1/%.0f %s: time ratio %.3f (%.2fx the target)", F[fi], mod ? "model" : "samples",
               t[1] / t[0], t[1] / t[0] * F[fi]);
      }
    printf("\n");
    free(terms);
    free(cost);
    free(scr.alpha);
    free(scr.next);
  }
  free(X);
  free(T);
  free(Z);
  sw_msgbuf_free(&mb);
  sw_frame_destroy(&fr);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
  return 0;
}
