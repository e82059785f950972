/* cli.c: argument parsing helpers (cli.h), and the cluster options' of
 * render and bench (sw_cluster_cli_*, declared in cluster.h). */
#include "cli.h"
#include "cluster.h"
#include "sw_camera.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int
sw__bad(const char *cmd, const char *opt, const char *what, const char *s)
{
  fprintf(stderr, "coordinator %s: %s: %s, got '%s'\n", cmd, opt, what, s ? s : "");
  return -1;
}

int
sw_cli_double(const char *cmd, const char *opt, const char *s, double *out)
{
  char *end;
  errno = 0;
  double v = strtod(s, &end);
  if (end == s || *end != '\0' || errno == ERANGE || !isfinite(v))
    return sw__bad(cmd, opt, "expected a finite number", s);
  *out = v;
  return 0;
}

int
sw_cli_zoom(const char *cmd, const char *opt, const char *s, double *out)
{
  double z;
  if (sw_cli_double(cmd, opt, s, &z))
    return -1;
  /* sw_view_check's bounds, said as a usage error before anything loads. */
  if (!(z >= SW_VIEW_ZOOM_MIN && z <= SW_VIEW_ZOOM_MAX)) {
    char what[96];
    snprintf(what, sizeof what, "expected a zoom in [%g, %g]", SW_VIEW_ZOOM_MIN,
             SW_VIEW_ZOOM_MAX);
    return sw__bad(cmd, opt, what, s);
  }
  *out = z;
  return 0;
}

int
sw_cli_int(const char *cmd, const char *opt, const char *s, long lo, long hi, long *out)
{
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (end == s || *end != '\0' || errno == ERANGE || v < lo || v > hi) {
    char what[96];
    snprintf(what, sizeof what, "expected an integer in [%ld, %ld]", lo, hi);
    return sw__bad(cmd, opt, what, s);
  }
  *out = v;
  return 0;
}

int
sw_cli_u64(const char *cmd, const char *opt, const char *s, uint64_t *out)
{
  char *end;
  errno = 0;
  if (s[0] == '-')
    return sw__bad(cmd, opt, "expected a positive integer", s);
  unsigned long long v = strtoull(s, &end, 10);
  if (end == s || *end != '\0' || errno == ERANGE || v == 0)
    return sw__bad(cmd, opt, "expected a positive integer", s);
  *out = (uint64_t)v;
  return 0;
}

/* Parses "AxBxC..." with exactly n positive integer parts <= max. */
static int
sw__parse_xlist(const char *s, size_t n, unsigned long long max, unsigned long long *v)
{
  const char *p = s;
  for (size_t i = 0; i < n; i++) {
    char *end;
    if (*p < '0' || *p > '9')
      return -1;
    errno = 0;
    v[i] = strtoull(p, &end, 10);
    if (errno == ERANGE || v[i] == 0 || v[i] > max)
      return -1;
    p = end;
    if (i + 1 < n) {
      if (*p != 'x' && *p != 'X')
        return -1;
      p++;
    }
  }
  return *p == '\0' ? 0 : -1;
}

int
sw_cli_size2(const char *cmd, const char *opt, const char *s, int *w, int *h)
{
  unsigned long long v[2];
  if (sw__parse_xlist(s, 2, SW_VIEW_MAX_SIDE, v) != 0) {
    char what[96];
    snprintf(what, sizeof what, "expected WxH with 1 <= W, H <= %d", SW_VIEW_MAX_SIDE);
    return sw__bad(cmd, opt, what, s);
  }
  *w = (int)v[0];
  *h = (int)v[1];
  return 0;
}

int
sw_cli_dims3(const char *cmd, const char *opt, const char *s, size_t d[3])
{
  unsigned long long v[3];
  if (sw__parse_xlist(s, 3, (unsigned long long)1 << 32, v) != 0)
    return sw__bad(cmd, opt, "expected NXxNYxNZ, positive integers", s);
  for (int a = 0; a < 3; a++)
    d[a] = (size_t)v[a];
  return 0;
}

int
sw_cli_vec3(const char *cmd, const char *opt, const char *s, double v[3])
{
  const char *p = s;
  for (int a = 0; a < 3; a++) {
    char *end;
    v[a] = strtod(p, &end);
    if (end == p || !isfinite(v[a]) || (a < 2 && *end != ','))
      return sw__bad(cmd, opt, "expected X,Y,Z, three finite numbers", s);
    p = end + (a < 2);
  }
  if (*p != '\0')
    return sw__bad(cmd, opt, "expected X,Y,Z, three finite numbers", s);
  if (v[0] == 0 && v[1] == 0 && v[2] == 0)
    return sw__bad(cmd, opt, "the vector must not be zero", s);
  return 0;
}

int
sw_cli_spacing3(const char *cmd, const char *opt, const char *s, double sp[3])
{
  const char *p = s;
  for (int a = 0; a < 3; a++) {
    char *end;
    errno = 0;
    sp[a] = strtod(p, &end);
    /* An underflow (ERANGE with a subnormal or 0) is left to
     * sw_spacing_check below, which says what is wrong with it. */
    if (end == p || !isfinite(sp[a]) || !(sp[a] > 0))
      return sw__bad(cmd, opt, "expected SX,SY,SZ, three positive numbers", s);
    p = end;
    if (a < 2) {
      if (*p != ',')
        return sw__bad(cmd, opt, "expected SX,SY,SZ, three positive numbers", s);
      p++;
    }
  }
  if (*p != '\0')
    return sw__bad(cmd, opt, "expected SX,SY,SZ, three positive numbers", s);
  /* The same bounds as every reader's (sw_spacing_check). */
  sw_diag d;
  if (sw_spacing_check(sp, &d) != 0) {
    fprintf(stderr, "coordinator %s: %s: %s\n", cmd, opt, d.msg);
    return -1;
  }
  return 0;
}

int
sw_cli_scalar_type(const char *cmd, const char *opt, const char *s, sw_scalar_type *t)
{
  sw_scalar_type v = sw_scalar_from_name(s);
  if (v == SW_TYPE_UNKNOWN)
    return sw__bad(cmd, opt, "expected uint8, int16, uint16 or float32", s);
  *t = v;
  return 0;
}

int
sw_cli_volume_option(const char *cmd, sw_cli_volume *v, const char *opt,
                     const char *arg)
{
  if (strcmp(opt, "dims") == 0) {
    v->have_raw = 1;
    return sw_cli_dims3(cmd, "--dims", arg, v->opts.raw_dims) ? -1 : 1;
  }
  if (strcmp(opt, "type") == 0)
    return sw_cli_scalar_type(cmd, "--type", arg, &v->opts.raw_type) ? -1 : 1;
  if (strcmp(opt, "spacing") == 0)
    return sw_cli_spacing3(cmd, "--spacing", arg, v->opts.raw_spacing) ? -1 : 1;
  if (strcmp(opt, "endian") == 0) {
    if (strcmp(arg, "little") == 0)
      v->opts.raw_big_endian = 0;
    else if (strcmp(arg, "big") == 0)
      v->opts.raw_big_endian = 1;
    else
      return sw__bad(cmd, "--endian", "expected little or big", arg);
    return 1;
  }
  if (strcmp(opt, "max-voxels") == 0)
    return sw_cli_u64(cmd, "--max-voxels", arg, &v->opts.max_voxels) ? -1 : 1;
  return 0;
}

void
sw_cli_frame_path(char *buf, size_t len, const char *path, int i, int n)
{
  if (n <= 1) {
    snprintf(buf, len, "%s", path);
    return;
  }
  int digits = 1;
  for (int m = n - 1; m >= 10; m /= 10)
    digits++;
  if (digits < 3)
    digits = 3;
  const char *slash = strrchr(path, '/');
  const char *dot = strrchr(path, '.');
  if (dot == NULL || (slash != NULL && dot < slash))
    dot = path + strlen(path);
  snprintf(buf, len, "%.*s_%0*d%s", (int)(dot - path), path, digits, i, dot);
}

/* ---- the cluster's options (declared in cluster.h) ---- */


int
sw_cluster_cli_partition(const char *cmd, const char *arg, sw_partition_method *out)
{
  sw_partition_method m = sw_partition_method_from_name(arg);
  if (m == SW_PARTITION_UNKNOWN) {
    fprintf(stderr, "coordinator %s: --partition: expected m1, m2, m3, m4 or weighted, got '%s'\n",
            cmd, arg);
    return -1;
  }
  *out = m;
  return 0;
}

int
sw_cluster_cli_slow(const char *cmd, const char *arg, int *index, double *factor)
{
  char *end;
  long i = strtol(arg, &end, 10);
  double f = 0;
  int ok = arg[0] >= '0' && arg[0] <= '9' && *end == ':' && i >= 0 && i < 4096;
  if (ok) {
    const char *fs = end + 1;
    f = strtod(fs, &end);
    ok = fs[0] != '\0' && *end == '\0' && f >= 1.0 && f <= 1000.0;
  }
  if (!ok) {
    fprintf(stderr, "coordinator %s: --slow-worker: expected I:F (worker index from 0, factor "
                    "in [1, 1000]), got '%s'\n", cmd, arg);
    return -1;
  }
  *index = (int)i;
  *factor = f;
  return 0;
}

int
sw_cluster_cli_ms(const char *cmd, const char *opt, const char *arg, double *ms)
{
  char *end;
  double v = strtod(arg, &end);
  if (arg[0] == '\0' || *end != '\0' || !(v > 0 && v <= 600000)) {
    fprintf(stderr, "coordinator %s: %s: expected milliseconds in (0, 600000], got '%s'\n", cmd,
            opt, arg);
    return -1;
  }
  *ms = v;
  return 0;
}

int
sw_cluster_cli_check(const char *cmd, const sw_cluster_opts *o, int have_partition)
{
  int cluster = o->workers > 0 || o->hosts_file != NULL;
  if (o->workers > 0 && o->hosts_file != NULL) {
    fprintf(stderr, "coordinator %s: --workers and --hosts exclude each other\n", cmd);
    return -1;
  }
  if (!cluster && (have_partition || o->listen != NULL || o->worker_path != NULL ||
                   o->remote_worker != NULL || o->slow_factor > 0 || o->pipeline > 0 ||
                   o->warp_late || o->warp)) {
    fprintf(stderr, "coordinator %s: --partition, --listen, --worker-path, --remote-worker, "
                    "--slow-worker, --pipeline, --warp-late and --warp need --workers N or "
                    "--hosts FILE\n", cmd);
    return -1;
  }
  if (o->transport == SW_CLUSTER_TRANSPORT_SHM && o->workers == 0) {
    fprintf(stderr, "coordinator %s: --transport shm needs --workers N (workers this process "
                    "forks; ssh workers cannot share its memory)\n", cmd);
    return -1;
  }
  if (o->warp_late && o->warp == SW_CLUSTER_WARP_WORKERS) {
    fprintf(stderr, "coordinator %s: --warp-late is the coordinator's warp; not with --warp "
                    "workers\n", cmd);
    return -1;
  }
  if (o->method == SW_PARTITION_M1 && o->workers > 0 && (o->workers & (o->workers - 1)) != 0) {
    fprintf(stderr, "coordinator %s: --partition m1 (binary swap) needs a power-of-two number "
                    "of workers, not %d\n", cmd, o->workers);
    return -1;
  }
  if (o->hosts_file != NULL && o->listen == NULL) {
    fprintf(stderr, "coordinator %s: --hosts needs --listen ADDR:PORT with an address the "
                    "hosts can reach (the default, 127.0.0.1, is this machine only)\n", cmd);
    return -1;
  }
  if (o->hosts_file != NULL && o->slow_factor > 0) {
    fprintf(stderr, "coordinator %s: --slow-worker applies to local workers (--workers) only\n",
            cmd);
    return -1;
  }
  if (o->workers > 0 && o->slow_factor > 0 && o->slow_index >= o->workers) {
    fprintf(stderr, "coordinator %s: --slow-worker: worker %d of %d (they count from 0)\n", cmd,
            o->slow_index, o->workers);
    return -1;
  }
  if (o->listen != NULL) {
    struct sockaddr_storage a;
    sw_diag d = { "" };
    if (sw_cluster_parse_listen(&a, o->listen, &d) != 0) {
      fprintf(stderr, "coordinator %s: %s\n", cmd, d.msg);
      return -1;
    }
  }
  return 0;
}

int
sw_cluster_cli_option(const char *cmd, sw_cluster_opts *o, int *have_partition,
                      const char *name, const char *arg)
{
  if (strcmp(name, "workers") == 0) {
    char *end;
    long l = strtol(arg, &end, 10);
    if (end == arg || *end != '\0' || l < 1 || l > SW_CENGINE_MAX_WORKERS) {
      fprintf(stderr, "coordinator %s: --workers: expected an integer in [1, %d], got '%s'\n",
              cmd, SW_CENGINE_MAX_WORKERS, arg);
      return -1;
    }
    o->workers = (int)l;
  } else if (strcmp(name, "hosts") == 0) {
    o->hosts_file = arg;
  } else if (strcmp(name, "partition") == 0) {
    if (sw_cluster_cli_partition(cmd, arg, &o->method))
      return -1;
    *have_partition = 1;
  } else if (strcmp(name, "listen") == 0) {
    o->listen = arg;
  } else if (strcmp(name, "worker-path") == 0) {
    o->worker_path = arg;
  } else if (strcmp(name, "remote-worker") == 0) {
    o->remote_worker = arg;
  } else if (strcmp(name, "respawn") == 0) {
    o->respawn = 1;
  } else if (strcmp(name, "pipeline") == 0) {
    long l;
    if (sw_cli_int(cmd, "--pipeline", arg, 1, SW_CENGINE_MAX_DEPTH, &l))
      return -1;
    o->pipeline = (int)l;
  } else if (strcmp(name, "warp-late") == 0) {
    o->warp_late = 1;
  } else if (strcmp(name, "warp") == 0) {
    if (strcmp(arg, "auto") == 0) {
      o->warp = SW_CLUSTER_WARP_AUTO;
    } else if (strcmp(arg, "workers") == 0) {
      o->warp = SW_CLUSTER_WARP_WORKERS;
    } else if (strcmp(arg, "coordinator") == 0) {
      o->warp = SW_CLUSTER_WARP_COORDINATOR;
    } else {
      fprintf(stderr, "coordinator %s: --warp: expected auto, workers or coordinator, got '%s'\n",
              cmd, arg);
      return -1;
    }
  } else if (strcmp(name, "transport") == 0) {
    if (strcmp(arg, "auto") == 0) {
      o->transport = SW_CLUSTER_TRANSPORT_AUTO;
    } else if (strcmp(arg, "tcp") == 0) {
      o->transport = SW_CLUSTER_TRANSPORT_TCP;
    } else if (strcmp(arg, "shm") == 0) {
      o->transport = SW_CLUSTER_TRANSPORT_SHM;
    } else {
      fprintf(stderr, "coordinator %s: --transport: expected tcp, shm or auto, got '%s'\n", cmd,
              arg);
      return -1;
    }
  } else if (strcmp(name, "heartbeat-ms") == 0) {
    if (sw_cluster_cli_ms(cmd, "--heartbeat-ms", arg, &o->heartbeat_ms))
      return -1;
  } else if (strcmp(name, "slow-worker") == 0) {
    if (sw_cluster_cli_slow(cmd, arg, &o->slow_index, &o->slow_factor))
      return -1;
  } else {
    return 0;
  }
  return 1;
}
