/* worker/options.c: bin/worker's command line (options, usage, defaults)
 * and its logging (every line "worker NAME: ...").
 */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "sw_exit.h"
#include "sw_proto.h"

#include "worker.h"

char sw__log_name[SW_PROTO_NAME_MAX + 1] = "";
int sw__verbose = 0;

static void
sw__vlog(const char *fmt, va_list ap)
{
  char line[2048];
  vsnprintf(line, sizeof line, fmt, ap);
  if (sw__log_name[0] != '\0')
    fprintf(stderr, "worker %s: %s\n", sw__log_name, line);
  else
    fprintf(stderr, "worker: %s\n", line);
}

void
sw__err(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
}

void
sw__info(const char *fmt, ...)
{
  if (!sw__verbose)
    return;
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
}

static void
sw__usage(FILE *f)
{
  fprintf(f,
          "usage: worker --connect HOST:PORT [OPTIONS] < secret\n"
          "\n"
          "The cluster's render process: connects to a coordinator, proves the shared\n"
          "secret, renders the strips of each frame it is sent.  The secret is read as\n"
          "one line from standard input (never from the command line).  Normally\n"
          "started by `coordinator render|bench --workers N` or `--hosts FILE`.\n"
          "\n"
          "  --connect HOST:PORT   the coordinator's address (IPv6 as [ADDR]:PORT)\n"
          "  --name NAME           name in the coordinator's logs (default hostname:pid;\n"
          "                        1..64 printable characters)\n"
          "  --threads K           render threads, 1..1024 (default: the CPUs its cgroup's\n"
          "                        quota and its affinity allow, at least 1)\n"
          "  --heartbeat-ms MS     heartbeat interval, also while rendering, 10..600000\n"
          "                        (default 250; the coordinator passes 100)\n"
          "  --peer-timeout-ms MS  exit 1 after MS without a byte from the coordinator\n"
          "                        (default 0: never; the coordinator passes 4000)\n"
          "  --strip-level L       zlib level of the strips it sends, 0..9, raw, runs\n"
          "                        (raw with the transparent pixels left out) or auto\n"
          "                        (default auto: 0, stored, over loopback, where\n"
          "                        compressing costs more than it saves; else 1, or\n"
          "                        runs when the coordinator asks, its link being fast)\n"
          "  --shm-fd FD           the strip ring its coordinator forked it with (an\n"
          "                        inherited memfd): strip bodies go there, not over\n"
          "                        TCP (given by `coordinator --transport shm|auto`)\n"
          "  --slow F              stretch every render by F, 1..1000 (tests and\n"
          "                        benchmarks of heterogeneous clusters only)\n"
          "  --verbose             log every event on stderr (default: errors only)\n"
          "  --help                this text\n"
          "\n"
          "Exit status: 0 after the coordinator says BYE or closes the connection,\n"
          "1 on a failure (connection, refused secret, protocol violation), 2 on a\n"
          "usage error.\n");
}

static int
sw__usage_error(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

static int
sw__usage_error(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
  fprintf(stderr, "worker: run `worker --help` for the options\n");
  return SW_EXIT_USAGE;
}

static int
sw__parse_long(const char *opt, const char *s, long lo, long hi, long *out)
{
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (s[0] == '\0' || *end != '\0' || errno != 0 || v < lo || v > hi) {
    sw__usage_error("%s: expected an integer in %ld..%ld, got \"%s\"", opt, lo, hi, s);
    return -1;
  }
  *out = v;
  return 0;
}

static int
sw__printable_name(const char *s)
{
  size_t n = strlen(s);
  if (n == 0 || n > SW_PROTO_NAME_MAX)
    return 0;
  for (size_t i = 0; i < n; i++)
    if ((unsigned char)s[i] < 0x20 || (unsigned char)s[i] > 0x7e)
      return 0;
  return 1;
}

/* hostname:pid, the hostname shortened so the whole fits a HELLO name and
 * anything unprintable replaced. */
static void
sw__default_name(char out[SW_PROTO_NAME_MAX + 1])
{
  char host[256];
  if (gethostname(host, sizeof host) != 0)
    strcpy(host, "worker");
  host[sizeof host - 1] = '\0';
  char pid[24];
  snprintf(pid, sizeof pid, ":%ld", (long)getpid());
  int keep = SW_PROTO_NAME_MAX - (int)strlen(pid);
  for (char *c = host; *c; c++)
    if ((unsigned char)*c < 0x20 || (unsigned char)*c > 0x7e)
      *c = '?';
  snprintf(out, SW_PROTO_NAME_MAX + 1, "%.*s%s", keep, host[0] ? host : "worker", pid);
}

/* Returns -1 to go on, or an exit status. */
int
sw__parse_args(sw_worker_opts *o, int argc, char **argv)
{
  memset(o, 0, sizeof *o);
  o->slow = 1.0;
  o->heartbeat_ms = 250;
  o->strip_level = -1;
  o->shm_fd = -1;
  const char *name = NULL;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      sw__usage(stdout);
      return SW_EXIT_OK;
    }
    if (strcmp(a, "--verbose") == 0) {
      o->verbose = 1;
      continue;
    }
    /* Every other option takes a value, as "--opt VALUE" or "--opt=VALUE". */
    static const char *const with_value[] = { "--connect", "--name", "--threads", "--slow",
                                              "--heartbeat-ms", "--peer-timeout-ms",
                                              "--strip-level", "--shm-fd" };
    const char *opt = NULL, *val = NULL;
    for (size_t k = 0; k < sizeof with_value / sizeof with_value[0]; k++) {
      size_t n = strlen(with_value[k]);
      if (strcmp(a, with_value[k]) == 0) {
        if (i + 1 >= argc)
          return sw__usage_error("%s needs a value", a);
        opt = with_value[k];
        val = argv[++i];
        break;
      }
      if (strncmp(a, with_value[k], n) == 0 && a[n] == '=') {
        opt = with_value[k];
        val = a + n + 1;
        break;
      }
    }
    if (opt == NULL)
      return sw__usage_error("unknown option \"%s\"", a);
    long v;
    if (strcmp(opt, "--connect") == 0) {
      o->connect = val;
    } else if (strcmp(opt, "--name") == 0) {
      if (!sw__printable_name(val))
        return sw__usage_error("--name: 1..%d printable ASCII characters, got \"%s\"",
                               SW_PROTO_NAME_MAX, val);
      name = val;
    } else if (strcmp(opt, "--threads") == 0) {
      if (sw__parse_long(opt, val, 0, 1024, &v) != 0)
        return SW_EXIT_USAGE;
      o->threads = (int)v;
    } else if (strcmp(opt, "--heartbeat-ms") == 0) {
      if (sw__parse_long(opt, val, 10, 600000, &v) != 0)
        return SW_EXIT_USAGE;
      o->heartbeat_ms = (int)v;
    } else if (strcmp(opt, "--strip-level") == 0) {
      if (strcmp(val, "auto") == 0) {
        o->strip_level = -1;
      } else if (strcmp(val, "raw") == 0) {
        o->strip_level = SW_PROTO_LEVEL_RAW;
      } else if (strcmp(val, "runs") == 0) {
        o->strip_level = SW_PROTO_LEVEL_RUNS;
      } else {
        char *end;
        errno = 0;
        v = strtol(val, &end, 10);
        if (val[0] == '\0' || *end != '\0' || errno != 0 || v < 0 || v > 9)
          return sw__usage_error("--strip-level: expected 0..9, raw, runs or auto, got \"%s\"",
                                 val);
        o->strip_level = (int)v;
      }
    } else if (strcmp(opt, "--shm-fd") == 0) {
      if (sw__parse_long(opt, val, 3, 65535, &v) != 0)
        return SW_EXIT_USAGE;
      o->shm_fd = (int)v;
    } else if (strcmp(opt, "--peer-timeout-ms") == 0) {
      if (sw__parse_long(opt, val, 0, 86400000, &v) != 0)
        return SW_EXIT_USAGE;
      o->peer_timeout_ms = (int)v;
    } else { /* --slow */
      char *end;
      errno = 0;
      double f = strtod(val, &end);
      if (val[0] == '\0' || *end != '\0' || errno != 0 || !isfinite(f) || f < 1.0 || f > 1000.0)
        return sw__usage_error("--slow: expected a number in [1, 1000], got \"%s\"", val);
      o->slow = f;
    }
  }
  if (o->connect == NULL)
    return sw__usage_error("--connect HOST:PORT is required");
  if (name != NULL)
    snprintf(o->name, sizeof o->name, "%s", name);
  else
    sw__default_name(o->name);
  return -1;
}
