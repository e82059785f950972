/* band-cpu.c: the CPU a cluster frame costs with --warp coordinator (STRIPs)
 * and --warp workers (BANDs), without sockets: 2 in-memory workers of 1
 * thread and the coordinator engine in this one thread, the two paths
 * alternating frame by frame on the same views, every pair of images
 * compared bit for bit.  Process CPU time, so a loaded machine disturbs it
 * little (README, "Workers warp their bands").  Build and run:
 *   cc -O2 -std=c11 -D_POSIX_C_SOURCE=200809L -Icommon/base -Icommon/data \
 *     -Icommon/render -Icommon/cluster -o build/band-cpu scripts/band-cpu.c \
 *     build/release/libshearwarp.a -luv -lz -lsodium -lm -pthread -lgdcmMSFF -lgdcmDSED \
 *     -lgdcmDICT -lgdcmIOD -lgdcmCommon -lnifti2 -lznz -lstdc++ -lturbojpeg
 *   build/band-cpu [VOLUME [TF [SIZE [SHADE [VIEWS]]]]]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "sw_cengine.h"
#include "sw_wengine.h"
#include "sw_tf.h"
#include "sw_volume.h"

static double cpu_ms(void) { struct timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return t.tv_sec * 1e3 + t.tv_nsec / 1e6; }
static sw_diag d;
#define CK(x) do { if ((x) != 0) { fprintf(stderr, "%s: %s\n", #x, d.msg); exit(1); } } while (0)

typedef struct { sw_cengine *ce; sw_wengine *w[2]; int id[2]; double t_work, t_recv, t_decode; int done; } cl;

static void deliver(cl *c, int k, sw_msgbuf *b, int to_worker, sw_msgbuf *replies) {
  size_t off = 0;
  while (off < b->n) {
    sw_msg_header h; CK(sw_wire_parse_header(b->p + off, &h, &d));
    sw_msg m; memset(&m, 0, sizeof m);
    double t0 = cpu_ms();
    CK(sw_proto_decode(&m, &h, b->p + off + SW_PROTO_HEADER_SIZE, &d));
    double t1 = cpu_ms();
    if (to_worker) { CK(sw_wengine_handle(c->w[k], &m, replies, &d)); c->t_work += cpu_ms() - t0; }
    else {
      c->t_decode += t1 - t0;
      int r = h.type == SW_MSG_BAND ? sw_cengine_band(c->ce, c->id[k], h.id, &m.u.band, &d)
                                    : sw_cengine_strip(c->ce, c->id[k], h.id, &m.u.strip, &d);
      if (r < 0) { fprintf(stderr, "answer: %s\n", d.msg); exit(1); }
      c->done |= r; c->t_recv += cpu_ms() - t1;
    }
    sw_proto_msg_free(&m);
    off += SW_PROTO_HEADER_SIZE + h.length;
  }
  sw_msgbuf_clear(b);
}

int main(int argc, char **argv) {
  const char *vol_path = argc > 1 ? argv[1] : "/work/shared/data/bonsai.nhdr";
  const char *tfname = argc > 2 ? argv[2] : "ct-skin";
  int size = argc > 3 ? atoi(argv[3]) : 1024, shade = argc > 4 ? atoi(argv[4]) : 1;
  int views = argc > 5 ? atoi(argv[5]) : 24;
  sw_volume *vol; sw_tf *tf;
  CK(sw_volume_load(&vol, vol_path, NULL, &d));
  CK(sw_tf_preset(&tf, tfname, vol->vmin, vol->vmax, &d));
  sw_render_opts o = { .shade = shade, .threads = 1 };
  cl C[2]; sw_renderer *r[2];
  for (int b = 0; b < 2; b++) {
    memset(&C[b], 0, sizeof C[b]);
    CK(sw_renderer_create(&r[b], vol, tf, &o, &d));
    sw_cengine_opts eo = { .bands = b };
    CK(sw_cengine_create(&C[b].ce, r[b], SW_PARTITION_WEIGHTED, &eo, &d));
    sw_msgbuf scene; sw_msgbuf_init(&scene); CK(sw_cengine_scene(C[b].ce, &scene, &d));
    for (int k = 0; k < 2; k++) {
      CK(sw_wengine_create(&C[b].w[k], 1, 1.0, &d));
      sw_wengine_set_strip_level(C[b].w[k], 0);
      C[b].id[k] = sw_cengine_add_worker(C[b].ce, 0.0);
      sw_msgbuf cp, rep; sw_msgbuf_init(&cp); sw_msgbuf_init(&rep);
      sw_msgbuf_reserve(&cp, scene.n); memcpy(cp.p, scene.p, scene.n); cp.n = scene.n;
      deliver(&C[b], k, &cp, 1, &rep); sw_msgbuf_free(&cp); sw_msgbuf_free(&rep);
    }
    sw_msgbuf_free(&scene);
  }
  double sum[2][5] = { { 0 } };
  sw_image *img[2] = { NULL, NULL };
  const double el[4] = { 0, 30, 60, -30 };
  for (int pass = 0; pass < 2; pass++)
  for (int i = 0; i < views; i++) {
    for (int b = 0; b < 2; b++) {
      cl *c = &C[b];
      sw_view v = { 15.0 * i, el[i % 4], size, size, 1.0 };
      c->t_work = c->t_recv = c->t_decode = 0; c->done = 0;
      double t0 = cpu_ms();
      CK(sw_cengine_begin(c->ce, &v, (uint32_t)(pass * 1000 + i + 1), &d));
      double plan = cpu_ms() - t0;
      for (int round = 0; round < 3 && !c->done; round++)
        for (int k = 0; k < 2; k++) {
          sw_msgbuf to, rep; sw_msgbuf_init(&to); sw_msgbuf_init(&rep);
          double m0 = cpu_ms();
          CK(sw_cengine_messages(c->ce, c->id[k], &to, NULL, &d));
          plan += cpu_ms() - m0;
          deliver(c, k, &to, 1, &rep);
          deliver(c, k, &rep, 0, NULL);
          sw_msgbuf_free(&to); sw_msgbuf_free(&rep);
        }
      double f0 = cpu_ms();
      CK(sw_cengine_finish(c->ce, &img[b], &d));
      double fin = cpu_ms() - f0;
      if (pass == 1) { sum[b][0] += plan; sum[b][1] += c->t_work; sum[b][2] += c->t_decode; sum[b][3] += c->t_recv; sum[b][4] += fin; }
    }
    if (memcmp(img[0]->px, img[1]->px, (size_t)size * size * img[0]->channels * 4) != 0) { fprintf(stderr, "frame %d differs\n", i); return 1; }
  }
  for (int b = 0; b < 2; b++)
    printf("%-11s CPU ms a frame: plan %.2f, workers (render+answer, both) %.2f, coordinator decode %.2f, merge/band+seams %.2f, finish %.2f; coordinator total %.2f\n",
           b ? "bands" : "strips", sum[b][0] / views, sum[b][1] / views, sum[b][2] / views, sum[b][3] / views, sum[b][4] / views,
           (sum[b][0] + sum[b][2] + sum[b][3] + sum[b][4]) / views);
  return 0;
}
