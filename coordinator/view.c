/* view.c: `coordinator view`, its options and the loop that decides what
 * to render next (view.h). */
#include "view.h"

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sodium.h>
#include <uv.h>

#include "args.h"
#include "commands.h"
#include "sw_camera.h"
#include "sw_now.h"
#include "view_enc.h"
#include "view_json.h"
#include "view_scene.h"
#include "view_server.h"

static const char sw__view_help[] =
  "usage: coordinator view --volume FILE|phantom:N --tf FILE|PRESET\n"
  "                        [--workers N | --hosts FILE] [--http ADDR:PORT] ...\n"
  "\n"
  "Serves a page that shows the volume and turns it as you drag (rotate),\n"
  "scroll (zoom) or press the arrow keys; double-click resets the view.  It\n"
  "prints the address to open, with a random token that every request needs.\n"
  "\n"
  "  --http ADDR:PORT   where the page is served, default 127.0.0.1:0 (any port);\n"
  "                     the traffic is plain HTTP: keep it on loopback, or tunnel it\n"
  "  --azimuth DEG      the first view (default 0), and double-click's\n"
  "  --elevation DEG    in [-90, 90], default 0\n"
  "  --size WxH         the image, default 512x512\n"
  "  --zoom Z, --shade  the first view's zoom and shading\n"
  "  --high-on-cluster  render the resting high-quality frame on a second cluster\n"
  "                     (as many workers again) rather than here with every core\n"
  "The scene, renderer and cluster options are render's (see `coordinator render\n"
  "--help`): --dims --type --spacing --endian --max-voxels --threads --stop-alpha\n"
  "--tf-bins --supersample --substeps --workers --hosts --partition --listen\n"
  "--worker-path --remote-worker --slow-worker --heartbeat-ms --quiet.  Local\n"
  "workers that are lost are started again (--respawn is on).\n"
  "\n"
  "Exit status: 0 after SIGINT or SIGTERM, 1 on a failure, 2 on a usage error.\n";

enum { OPT_HTTP = SW_ARGS_OWN, OPT_AZ, OPT_EL, OPT_HIGH_CLUSTER };

static const struct option sw__view_opts[] = {
  { "http", required_argument, NULL, OPT_HTTP },
  { "azimuth", required_argument, NULL, OPT_AZ },
  { "elevation", required_argument, NULL, OPT_EL },
  { "high-on-cluster", no_argument, NULL, OPT_HIGH_CLUSTER },
  { NULL, 0, NULL, 0 },
};

typedef struct {
  sw_args s;
  const char *http;
  int high_on_cluster;
} sw__view_args;

/* A page's state that the frames follow. */
typedef struct {
  int open, strips, hello;
} sw__page;

typedef struct {
  sw__view_args a;
  sw_volume *vol;
  sw_view_scene sc;
  int have_scene;
  sw_view_server *srv;
  sw_view_enc *enc;
  uv_loop_t *loop;
  uv_signal_t sig[2];
  uv_timer_t tick;
  int stop;
  char token[SW_VIEW_TOKEN_LEN + 1];
  sw__page page[SW_VIEW_MAX_CLIENTS];
  /* The view the page wants, and when it last moved. */
  sw_view want, home;
  uint32_t in_seq;
  double in_ms, last_input_ms;
  /* What was sent last. */
  int have_shown;
  sw_view shown;            /* at full size */
  uint32_t shown_gen;
  sw_view_quality shown_q;
  int shown_rest;
  /* Frame pacing and figures. */
  int fast;
  double full_ms[3], probe_ms;   /* full-size moving frames' times */
  int nfull;
  uint32_t frame_seq;
  double sent_at[32];
  int nsent;
  sw_view_json j;
  unsigned char *msg;
  size_t msg_cap;
  char cmd_base[4096];
} sw__viewer;

static int
sw__view_option(void *ctx, int id, const char *arg)
{
  sw__view_args *a = ctx;
  switch (id) {
  case OPT_HTTP: a->http = arg; return 0;
  case OPT_HIGH_CLUSTER: a->high_on_cluster = 1; return 0;
  case OPT_AZ: return sw_cli_double("view", "--azimuth", arg, &a->s.view.azimuth);
  case OPT_EL:
    if (sw_cli_double("view", "--elevation", arg, &a->s.view.elevation)) return -1;
    if (a->s.view.elevation < -90 || a->s.view.elevation > 90)
      return sw_args_error(&a->s, "--elevation: must be in [-90, 90], got '%s'", arg);
    return 0;
  default: return -1;
  }
}

/* s single-quoted for a POSIX shell. */
static void
sw__shq(char *out, size_t cap, size_t *n, const char *s)
{
  *n += (size_t)snprintf(out + *n, *n < cap ? cap - *n : 0, " '");
  for (; *s && *n + 8 < cap; s++) {
    if (*s == '\'')
      *n += (size_t)snprintf(out + *n, cap - *n, "'\\''");
    else
      out[(*n)++] = *s;
  }
  *n += (size_t)snprintf(out + *n, *n < cap ? cap - *n : 0, "'");
}

/* The `coordinator render` options that give this scene, but for the view
 * and transfer function, which the page adds. */
static void
sw__cmd_base(sw__viewer *v)
{
  const sw_args *s = &v->a.s;
  char *o = v->cmd_base;
  size_t cap = sizeof v->cmd_base, n = 0;
  n += (size_t)snprintf(o, cap, "coordinator render --volume");
  sw__shq(o, cap, &n, s->vol.spec);
  const sw_volume_opts *vo = &s->vol.opts;
  if (s->vol.have_raw && n < cap)
    n += (size_t)snprintf(o + n, cap - n, " --dims %zux%zux%zu --type %s --spacing %.17g,%.17g,%.17g --endian %s",
                          vo->raw_dims[0], vo->raw_dims[1], vo->raw_dims[2], sw_scalar_name(vo->raw_type),
                          vo->raw_spacing[0] > 0 ? vo->raw_spacing[0] : 1.0,
                          vo->raw_spacing[1] > 0 ? vo->raw_spacing[1] : 1.0,
                          vo->raw_spacing[2] > 0 ? vo->raw_spacing[2] : 1.0,
                          vo->raw_big_endian ? "big" : "little");
  if (vo->max_voxels && n < cap)
    n += (size_t)snprintf(o + n, cap - n, " --max-voxels %llu", (unsigned long long)vo->max_voxels);
  if (s->stop_alpha > 0 && n < cap)
    n += (size_t)snprintf(o + n, cap - n, " --stop-alpha %.17g", s->stop_alpha);
  if (s->tf_bins > 0 && n < cap)
    n += (size_t)snprintf(o + n, cap - n, " --tf-bins %ld", s->tf_bins);
  if (n >= cap)
    snprintf(o, cap, "(the command line is too long to show)");
}

static void
sw__text(sw__viewer *v, int client, sw_view_json *j)
{
  if (j->failed)
    return;
  sw_view_server_text(v->srv, client, j->p, j->n);
}

/* The page's first message: the volume, its histogram, the presets, the
 * transfer function, the view and the command line's base. */
static void
sw__hello(sw__viewer *v, int client)
{
  sw_view_json j = { 0 };
  const sw_volume *vol = v->vol;
  sw_view_json_add(&j, "{\"type\":\"hello\",\"volume\":{\"spec\":");
  sw_view_json_str(&j, v->a.s.vol.spec);
  sw_view_json_add(&j, ",\"dims\":[%zu,%zu,%zu],\"spacing\":[%.17g,%.17g,%.17g],\"type\":\"%s\","
                   "\"vmin\":%.17g,\"vmax\":%.17g},\"hist\":[",
                   vol->dims[0], vol->dims[1], vol->dims[2], vol->spacing[0], vol->spacing[1],
                   vol->spacing[2], sw_scalar_name(vol->type), vol->vmin, vol->vmax);
  for (int i = 0; i < SW_VIEW_HIST_BINS; i++)
    sw_view_json_add(&j, "%s%llu", i ? "," : "", (unsigned long long)v->sc.hist[i]);
  sw_view_json_add(&j, "],\"presets\":[");
  const char *const *names = sw_tf_preset_names();
  for (int i = 0; names[i] != NULL; i++) {
    sw_view_json_add(&j, "%s", i ? "," : "");
    sw_view_json_str(&j, names[i]);
  }
  /* The standard views (SCENE.md), as the library names them. */
  static const char *const named[] = { "anterior", "left", "posterior", "right", "superior", "inferior" };
  sw_view_json_add(&j, "],\"views\":[");
  for (size_t i = 0, n = 0; i < sizeof named / sizeof named[0]; i++) {
    double az, el;
    if (sw_view_named(named[i], &az, &el, NULL) != 0)
      continue;
    sw_view_json_add(&j, "%s{\"name\":\"%s\",\"az\":%.17g,\"el\":%.17g}", n++ ? "," : "", named[i], az, el);
  }
  sw_view_json_add(&j, "],\"tf\":");
  sw_view_tf_json(v->sc.want_tf != NULL ? v->sc.want_tf : v->sc.tf,
                  v->sc.want_tf != NULL ? v->sc.want_name : v->sc.tf_name, &j);
  sw_view_json_add(&j, ",\"shade\":%d,\"size\":[%d,%d],\"view\":[%.17g,%.17g,%.17g],"
                   "\"home\":[%.17g,%.17g,%.17g],\"workers\":%d,\"partition\":\"%s\",\"cmd\":",
                   v->sc.want_shade, v->want.width, v->want.height, v->want.azimuth,
                   v->want.elevation, v->want.zoom, v->home.azimuth, v->home.elevation, v->home.zoom,
                   v->a.s.cluster.workers,
                   sw_partition_method_name(v->a.s.cluster.method ? v->a.s.cluster.method
                                                                  : SW_PARTITION_WEIGHTED));
  sw_view_json_str(&j, v->cmd_base);
  sw_view_json_add(&j, ",\"high\":[%g,%d],\"rest_ms\":%g,\"high_ms\":%g,\"min_fps\":%g}",
                   SW_VIEW_HIGH_SUPERSAMPLE, SW_VIEW_HIGH_SUBSTEPS, SW_VIEW_REST_MS, SW_VIEW_HIGH_MS,
                   SW_VIEW_MIN_FPS);
  sw__text(v, client, &j);
  sw_view_json_free(&j);
}

static void
sw__broadcast_tf(sw__viewer *v, const sw_tf *tf, const char *name)
{
  sw_view_json j = { 0 };
  sw_view_json_add(&j, "{\"type\":\"tf\",\"tf\":");
  sw_view_tf_json(tf, name, &j);
  sw_view_json_add(&j, "}");
  for (int c = 0; c < SW_VIEW_MAX_CLIENTS; c++)
    if (v->page[c].open)
      sw__text(v, c, &j);
  sw_view_json_free(&j);
}

/* The editor's points as a .tf text, parsed by the library's own parser. */
static int
sw__tf_from_msg(sw_tf **out, const sw_view_msg *m, sw_diag *d)
{
  char text[SW_VIEW_TF_MAX_POINTS * 5 * 26 + 64];
  size_t n = 0;
  for (int i = 0; i < m->npoints; i++) {
    n += (size_t)snprintf(text + n, sizeof text - n, "%.17g %.17g", m->value[i], m->alpha[i]);
    for (int c = 0; c < m->channels; c++)
      n += (size_t)snprintf(text + n, sizeof text - n, " %.17g", m->color[i * m->channels + c]);
    n += (size_t)snprintf(text + n, sizeof text - n, "\n");
  }
  return sw_tf_parse(out, text, n, "the page's transfer function", d);
}

static void
sw__on_open(void *arg, int client)
{
  sw__viewer *v = arg;
  v->page[client] = (sw__page){ 1, 0, 1 };
  sw__hello(v, client);
  v->have_shown = 0;   /* the new page needs a frame */
}

static void
sw__on_close(void *arg, int client)
{
  sw__viewer *v = arg;
  v->page[client].open = 0;
}

static void
sw__on_message(void *arg, int client, const sw_view_msg *m)
{
  sw__viewer *v = arg;
  double now = sw_now_ms();
  sw_diag d = { "" };
  sw_tf *tf = NULL;
  switch (m->type) {
  case SW_VIEW_MSG_VIEW:
    v->want.azimuth = m->azimuth;
    v->want.elevation = m->elevation;
    v->want.zoom = m->zoom;
    v->in_seq = m->seq;
    v->in_ms = now;
    v->last_input_ms = now;
    break;
  case SW_VIEW_MSG_SHADE:
    sw_view_scene_want_shade(&v->sc, m->flag);
    v->last_input_ms = now;
    break;
  case SW_VIEW_MSG_PRESET:
    if (sw_tf_preset(&tf, m->preset, v->vol->vmin, v->vol->vmax, &d) != 0)
      break;
    sw__broadcast_tf(v, tf, m->preset);
    sw_view_scene_want_tf(&v->sc, tf, m->preset);
    v->last_input_ms = now;
    break;
  case SW_VIEW_MSG_TF:
    if (sw__tf_from_msg(&tf, m, &d) != 0)
      break;
    sw_view_scene_want_tf(&v->sc, tf, "edited");
    v->in_seq = m->seq;
    v->in_ms = now;
    v->last_input_ms = now;
    break;
  case SW_VIEW_MSG_STRIPS:
    v->page[client].strips = m->flag;
    v->have_shown = v->have_shown && !m->flag;   /* draw them now */
    break;
  default:
    break;
  }
  if (d.msg[0] != '\0') {
    sw_view_json j = { 0 };
    sw_view_json_add(&j, "{\"type\":\"error\",\"error\":");
    sw_view_json_str(&j, d.msg);
    sw_view_json_add(&j, "}");
    sw__text(v, client, &j);
    sw_view_json_free(&j);
  }
}

static int
sw__any_ready(const sw__viewer *v)
{
  for (int c = 0; c < SW_VIEW_MAX_CLIENTS; c++)
    if (v->page[c].open && sw_view_server_ready(v->srv, c))
      return 1;
  return 0;
}

static int
sw__same_view(const sw_view *a, const sw_view *b)
{
  return a->azimuth == b->azimuth && a->elevation == b->elevation && a->zoom == b->zoom &&
         a->width == b->width && a->height == b->height;
}

/* What to render next: 0 nothing, else 1 with the quality and whether it
 * is a resting frame. */
static int
sw__next(sw__viewer *v, double now, sw_view_quality *q, int *rest)
{
  if (!sw__any_ready(v))
    return 0;
  int moved = !v->have_shown || !sw__same_view(&v->want, &v->shown) ||
              sw_view_scene_pending(&v->sc) || v->shown_gen != v->sc.gen;
  int resting = now - v->last_input_ms >= SW_VIEW_REST_MS;
  if (moved) {
    *rest = 0;
    *q = SW_VIEW_Q_DEFAULT;
    /* Too slow at full size: half size, and a full-size probe every 2 s. */
    if (v->fast && now - v->probe_ms < 2000.0)
      *q = SW_VIEW_Q_FAST;
    if (resting)   /* the input stopped already: straight to the resting frame */
      *rest = 1, *q = SW_VIEW_Q_DEFAULT;
    return 1;
  }
  if (!resting)
    return 0;
  if (!v->shown_rest || v->shown_q < SW_VIEW_Q_DEFAULT) {
    *rest = 1;
    *q = SW_VIEW_Q_DEFAULT;
    return 1;
  }
  if (v->shown_q == SW_VIEW_Q_DEFAULT && now - v->last_input_ms >= SW_VIEW_HIGH_MS) {
    *rest = 1;
    *q = SW_VIEW_Q_HIGH;
    return 1;
  }
  return 0;
}

static const char *const sw__qname[SW_VIEW_Q_LAST] = { "fast", "default", "high" };

static double
sw__fps(sw__viewer *v, double now)
{
  int n = 0;
  int k = v->nsent < 32 ? v->nsent : 32;
  for (int i = 0; i < k; i++)
    n += now - v->sent_at[i] <= 1000.0;
  return n;
}

/* Renders (or reuses) the frame, encodes it and queues it for every page. */
static int
sw__frame(sw__viewer *v, sw_view_quality q, int rest, sw_diag *d)
{
  double t0 = sw_now_ms();
  sw_view want = v->want;
  uint32_t in_seq = v->in_seq;
  double in_ms = v->in_ms;
  int rendered = 1;
  /* A resting frame of what is already on screen at default quality is
   * the same image: only its encoding changes. */
  if (rest && q == SW_VIEW_Q_DEFAULT && v->have_shown && v->shown_q == SW_VIEW_Q_DEFAULT &&
      sw__same_view(&want, &v->shown) && v->shown_gen == v->sc.gen && !sw_view_scene_pending(&v->sc))
    rendered = 0;
  else if (sw_view_scene_render(&v->sc, &want, q, d) != 0)
    return -1;
  double t1 = sw_now_ms();
  const unsigned char *img;
  size_t len;
  int err = rest ? sw_view_enc_png(v->enc, v->sc.img, &img, &len, d)
                 : sw_view_enc_jpeg(v->enc, v->sc.img, SW_VIEW_JPEG_QUALITY, &img, &len, d);
  if (err)
    return -1;
  double t2 = sw_now_ms();
  if (rendered && q == SW_VIEW_Q_DEFAULT && !rest) {
    /* The median of the last three full-size moving frames: one slow frame
     * (a principal axis encoded, the machine busy) does not decide. */
    v->full_ms[v->nfull++ % 3] = t2 - t0;
    double a = v->full_ms[0], b = v->full_ms[1], c = v->full_ms[2];
    double med = v->nfull < 3 ? t2 - t0 : fmax(fmin(a, b), fmin(fmax(a, b), c));
    v->fast = med > 1000.0 / SW_VIEW_MIN_FPS;
    v->probe_ms = t2;
  }
  v->frame_seq++;
  v->sent_at[v->nsent++ % 32] = t2;
  for (int c = 0; c < SW_VIEW_MAX_CLIENTS; c++) {
    if (!v->page[c].open)
      continue;
    sw_view_json *j = &v->j;
    sw_view_json_reset(j);
    const sw_view *rv = &v->sc.view;
    sw_view_json_add(j, "{\"type\":\"frame\",\"seq\":%u,\"input\":%u,\"quality\":\"%s\",\"rest\":%d,"
                     "\"format\":\"%s\",\"width\":%d,\"height\":%d,\"full\":[%d,%d],"
                     "\"view\":[%.17g,%.17g,%.17g],\"shade\":%d,\"supersample\":%g,\"substeps\":%d,"
                     "\"gen\":%u,\"render_ms\":%.3f,\"encode_ms\":%.3f,\"server_ms\":%.3f,"
                     "\"rendered\":%d,\"bytes\":%zu,\"fps\":%g,\"dropped\":%llu,\"tf\":",
                     v->frame_seq, in_seq, sw__qname[q], rest, rest ? "png" : "jpeg", rv->width,
                     rv->height, want.width, want.height, want.azimuth, want.elevation, want.zoom,
                     v->sc.shade,
                     q == SW_VIEW_Q_HIGH ? fmax(v->a.s.supersample, SW_VIEW_HIGH_SUPERSAMPLE)
                                         : (v->a.s.supersample > 0 ? v->a.s.supersample : 1.0),
                     q == SW_VIEW_Q_HIGH ? (v->a.s.substeps > SW_VIEW_HIGH_SUBSTEPS ? v->a.s.substeps
                                                                                   : SW_VIEW_HIGH_SUBSTEPS)
                                         : (v->a.s.substeps > 0 ? v->a.s.substeps : 1),
                     v->sc.gen, rendered ? v->sc.render_ms : 0.0, t2 - t1, t2 - in_ms, rendered, len,
                     sw__fps(v, t2), (unsigned long long)sw_view_server_dropped(v->srv, c));
    sw_view_json_str(j, v->sc.tf_name);
    sw_view_json_add(j, ",");
    sw_view_scene_report(&v->sc, j, v->page[c].strips);
    sw_view_json_add(j, "}");
    if (j->failed)
      return sw_diag_set(d, SW_ENOMEM, "view: out of memory for a frame's report"), -1;
    size_t total = 4 + j->n + len;
    if (sw_grow((void **)&v->msg, &v->msg_cap, total, 1) != 0)
      return sw_diag_set(d, SW_ENOMEM, "view: out of memory for a frame"), -1;
    uint32_t jl = (uint32_t)j->n;
    unsigned char le[4] = { (unsigned char)jl, (unsigned char)(jl >> 8), (unsigned char)(jl >> 16),
                            (unsigned char)(jl >> 24) };
    memcpy(v->msg, le, 4);
    memcpy(v->msg + 4, j->p, j->n);
    memcpy(v->msg + 4 + j->n, img, len);
    if (sw_view_server_frame(v->srv, c, v->msg, total) != 0)
      return sw_diag_set(d, SW_ENOMEM, "view: out of memory for a frame"), -1;
  }
  v->have_shown = 1;
  v->shown = want;
  v->shown_gen = v->sc.gen;
  v->shown_q = q;
  v->shown_rest = rest;
  return 0;
}

static void
sw__on_signal(uv_signal_t *h, int signum)
{
  (void)signum;
  sw__viewer *v = h->data;
  v->stop = 1;
}

static void
sw__on_tick(uv_timer_t *t)
{
  (void)t;   /* it only wakes the loop, so rest and the cluster's turn come on time */
}

static void
sw__on_closed(uv_handle_t *h)
{
  (void)h;
}

static int
sw__parse(int argc, char **argv, sw__view_args *a)
{
  memset(a, 0, sizeof *a);
  sw_args_init(&a->s, "view");
  a->s.view.width = a->s.view.height = 512;
  int pr = sw_args_parse(&a->s, sw__view_opts, sw__view_option, a, argc, argv);
  if (pr != 0)
    return pr;
  if (a->s.vol.spec == NULL || a->s.tf == NULL)
    return sw_args_error(&a->s, "--volume and --tf are required (see --help)");
  if (sw_args_finish(&a->s) != 0)
    return -1;
  /* The page toggles shading, which a projection refuses: composite only. */
  if (a->s.mode != 0)
    return sw_args_error(&a->s, "--mode: the viewer shows the composite mode only; use "
                                "`coordinator render --mode` for MIP and MinIP");
  if (a->high_on_cluster && !a->s.cluster_on)
    return sw_args_error(&a->s, "--high-on-cluster needs --workers or --hosts");
  if (a->http == NULL)
    a->http = "127.0.0.1:0";
  struct sockaddr_storage ss;
  sw_diag d = { "" };
  if (sw_cluster_parse_listen(&ss, a->http, &d) != 0) {
    /* The parser speaks of --listen, its first user. */
    const char *why = strncmp(d.msg, "--listen: ", 10) == 0 ? d.msg + 10 : d.msg;
    return sw_args_error(&a->s, "--http: %s", why);
  }
  return 0;
}

int
sw_cmd_view(int argc, char **argv)
{
  static sw__viewer v;   /* large; one per process */
  memset(&v, 0, sizeof v);
  int pr = sw__parse(argc, argv, &v.a);
  if (pr != 0)
    return sw_args_exit(pr, sw__view_help);
  const sw_args *s = &v.a.s;
  int status = SW_EXIT_FAIL;
  sw_diag d = { "" };
  sw_tf *tf = NULL;
  uv_loop_t loop;
  int have_loop = 0, have_handles = 0;

  if (sodium_init() < 0) {
    fprintf(stderr, "coordinator view: libsodium failed to start\n");
    return SW_EXIT_FAIL;
  }
  unsigned char rnd[SW_VIEW_TOKEN_LEN / 2];
  randombytes_buf(rnd, sizeof rnd);
  sodium_bin2hex(v.token, sizeof v.token, rnd, sizeof rnd);
  signal(SIGPIPE, SIG_IGN);

  if (sw_volume_load(&v.vol, s->vol.spec, &s->vol.opts, &d) != 0 ||
      sw_tf_from_spec(&tf, s->tf, v.vol->vmin, v.vol->vmax, &d) != 0)
    goto fail;
  if (uv_loop_init(&loop) != 0) {
    sw_diag_set(&d, SW_EIO, "cannot start the event loop");
    goto fail;
  }
  have_loop = 1;
  v.loop = &loop;
  sw_render_opts ro = { .shade = s->shade, .stop_alpha = s->stop_alpha, .tf_bins = (size_t)s->tf_bins,
                        .threads = s->cluster_on ? 0 : s->threads, .supersample = s->supersample,
                        .substeps = s->substeps };
  sw_cluster_opts co = s->cluster;
  co.respawn = co.hosts_file == NULL;   /* local workers come back when killed */
  int e = sw_view_scene_init(&v.sc, v.vol, &loop, &ro, &co, s->cluster_on, v.a.high_on_cluster, tf,
                             s->tf, s->shade, &d);
  v.have_scene = 1;
  tf = NULL;
  if (e != 0)
    goto fail;
  v.want = v.home = s->view;
  sw__cmd_base(&v);
  if (sw_view_enc_create(&v.enc, &d) != 0)
    goto fail;
  sw_view_server_cb cb = { &v, sw__on_open, sw__on_message, sw__on_close };
  if (sw_view_server_create(&v.srv, &loop, v.a.http, v.token, &cb, &d) != 0)
    goto fail;
  uv_signal_init(&loop, &v.sig[0]);
  uv_signal_init(&loop, &v.sig[1]);
  uv_timer_init(&loop, &v.tick);
  have_handles = 1;
  v.sig[0].data = v.sig[1].data = &v;
  uv_signal_start(&v.sig[0], sw__on_signal, SIGINT);
  uv_signal_start(&v.sig[1], sw__on_signal, SIGTERM);
  uv_timer_start(&v.tick, sw__on_tick, 20, 20);
  if (s->cluster_on) {
    sw_view_scene_tend(&v.sc, sw_now_ms(), 1, SW_VIEW_IDLE_TEND_MS, &d);
    if (v.sc.c[0].cl == NULL)
      fprintf(stderr, "coordinator view: the cluster did not start (%s); rendering here\n", d.msg);
    else if (!s->quiet)
      fprintf(stderr, "coordinator view: %d worker(s) joined\n", sw_cluster_workers(v.sc.c[0].cl));
    d.msg[0] = '\0';
  }
  {
    char host[64];
    snprintf(host, sizeof host, "%s", v.a.http);
    char *colon = strrchr(host, ':');
    if (colon != NULL)
      *colon = '\0';
    if (strcmp(host, "0.0.0.0") == 0 || strcmp(host, "[::]") == 0)
      fprintf(stderr, "coordinator view: serving on every interface; the page and its token "
                      "cross the network in plain text\n");
    printf("http://%s:%d/%s/\n", host, sw_view_server_port(v.srv), v.token);
    fflush(stdout);
  }

  while (!v.stop) {
    double now = sw_now_ms();
    sw_view_quality q;
    int rest;
    if (sw__next(&v, now, &q, &rest)) {
      /* A cluster that the frames do not use (the high quality's while
       * the view moves) still needs its heartbeats. */
      sw_view_scene_tend(&v.sc, now, 0, SW_VIEW_BUSY_TEND_MS, NULL);
      if (sw__frame(&v, q, rest, &d) != 0)
        goto fail;
      continue;
    }
    if (sw_view_scene_tend(&v.sc, now, 1, SW_VIEW_IDLE_TEND_MS, &d) && d.msg[0] != '\0') {
      fprintf(stderr, "coordinator view: a cluster did not start (%s); rendering here\n", d.msg);
      d.msg[0] = '\0';
    }
    if (!v.stop)
      uv_run(&loop, UV_RUN_ONCE);
  }
  status = SW_EXIT_OK;
  goto done;

fail:
  fprintf(stderr, "coordinator view: %s\n", d.msg);
done:
  if (have_handles) {
    uv_close((uv_handle_t *)&v.sig[0], sw__on_closed);
    uv_close((uv_handle_t *)&v.sig[1], sw__on_closed);
    uv_close((uv_handle_t *)&v.tick, sw__on_closed);
  }
  if (v.have_scene)
    sw_view_scene_free(&v.sc);
  sw_view_server_free(v.srv);
  if (have_loop) {
    uv_run(&loop, UV_RUN_NOWAIT);
    if (uv_loop_close(&loop) != 0 && !s->quiet)
      fprintf(stderr, "coordinator view: the event loop had handles left open\n");
  }
  sw_view_enc_free(v.enc);
  sw_view_json_free(&v.j);
  free(v.msg);
  sw_tf_free(tf);
  sw_volume_free(v.vol);
  return status;
}
