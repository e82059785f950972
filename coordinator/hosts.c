/* hosts.c: the hosts-file parser (the format is described in hosts.h).
 *
 * Everything a hosts file says ends up on an ssh command line, so the parser
 * accepts only what it must: host names, IPv4 and bracketed IPv6 addresses,
 * small slot counts and plain user names.  Input is bounded (file size, line
 * length, number of hosts) before anything is stored, and every error names
 * the file and the line.
 */
#include "hosts.h"
#include "sw_file.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>

static int
sw__host_char(int c)
{
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
         c == '.' || c == '-' || c == '_';
}

static int
sw__is_blank(int c)
{
  return c == ' ' || c == '\t';
}

/* Token t[0..n) quoted for an error message: printable ASCII as is, other
 * bytes as \xNN, long tokens cut. */
static const char *
sw__quote(char *buf, size_t cap, const char *t, size_t n)
{
  size_t o = 0;
  buf[o++] = '"';
  for (size_t i = 0; i < n && o + 8 < cap; i++) {
    unsigned char c = (unsigned char)t[i];
    if (c >= 0x20 && c <= 0x7e && c != '"' && c != '\\')
      buf[o++] = (char)c;
    else
      o += (size_t)snprintf(buf + o, cap - o, "\\x%02x", c);
    if (i == 47 && n > 48) {
      memcpy(buf + o, "...", 3);
      o += 3;
      break;
    }
  }
  buf[o++] = '"';
  buf[o] = '\0';
  return buf;
}

/* An IPv6 address, optionally with a %zone of host characters. */
static int
sw__valid_ipv6(const char *s, size_t n)
{
  char a[INET6_ADDRSTRLEN + 1];
  const char *pct = memchr(s, '%', n);
  size_t an = pct ? (size_t)(pct - s) : n;
  if (an == 0 || an >= sizeof a)
    return 0;
  if (pct != NULL) {
    size_t zn = n - an - 1;
    if (zn == 0 || zn > 64)
      return 0;
    for (size_t i = 0; i < zn; i++)
      if (!sw__host_char((unsigned char)pct[1 + i]))
        return 0;
  }
  memcpy(a, s, an);
  a[an] = '\0';
  struct in6_addr tmp;
  return inet_pton(AF_INET6, a, &tmp) == 1;
}

/* A host name or IPv4 address: host characters, not starting with '-' or
 * '.' (ssh would read a leading '-' as an option). */
static int
sw__valid_plain(const char *s, size_t n)
{
  if (n == 0 || n > 253 || s[0] == '-' || s[0] == '.')
    return 0;
  for (size_t i = 0; i < n; i++)
    if (!sw__host_char((unsigned char)s[i]))
      return 0;
  return 1;
}

int
sw_hosts_valid_name(const char *s)
{
  size_t n = strnlen(s, 256);
  if (n >= 256)
    return 0;
  return memchr(s, ':', n) != NULL ? sw__valid_ipv6(s, n) : sw__valid_plain(s, n);
}

static int
sw__valid_user_n(const char *s, size_t n)
{
  if (n == 0 || n > 63 || s[0] == '-')
    return 0;
  for (size_t i = 0; i < n; i++)
    if (!sw__host_char((unsigned char)s[i]))
      return 0;
  return 1;
}

int
sw_hosts_valid_user(const char *s)
{
  size_t n = strnlen(s, 64);
  return n < 64 && sw__valid_user_n(s, n);
}

/* Decimal slots in 1..SW_HOSTS_MAX_SLOTS, digits only. */
static int
sw__parse_slots(const char *s, size_t n, int *out)
{
  if (n == 0 || n > 6)
    return -1;
  int v = 0;
  for (size_t i = 0; i < n; i++) {
    if (s[i] < '0' || s[i] > '9')
      return -1;
    v = v * 10 + (s[i] - '0');
  }
  if (v < 1 || v > SW_HOSTS_MAX_SLOTS)
    return -1;
  *out = v;
  return 0;
}

/* The first character of t[0..n) that may not be in a host, for the error. */
static int
sw__bad_char(const char *t, size_t n)
{
  for (size_t i = 0; i < n; i++)
    if (!sw__host_char((unsigned char)t[i]))
      return (unsigned char)t[i];
  return 0;
}

static int
sw__host_error(sw_diag *diag, const char *fname, int line, const char *t, size_t n)
{
  char q[256];
  sw__quote(q, sizeof q, t, n);
  if (n == 0)
    return sw_diag_set(diag, SW_EPARSE, "%s:%d: empty host name", fname, line);
  if (n > 253)
    return sw_diag_set(diag, SW_EPARSE, "%s:%d: host name longer than 253 characters", fname,
                       line);
  if (t[0] == '-' || t[0] == '.')
    return sw_diag_set(diag, SW_EPARSE, "%s:%d: host %s may not start with '%c'", fname, line,
                       q, t[0]);
  if (memchr(t, '@', n) != NULL)
    return sw_diag_set(diag, SW_EPARSE, "%s:%d: host %s: write user=NAME instead of NAME@host",
                       fname, line, q);
  int c = sw__bad_char(t, n);
  if (c >= 0x21 && c <= 0x7e)
    return sw_diag_set(diag, SW_EPARSE,
                       "%s:%d: host %s has '%c', which a host name may not contain (letters, "
                       "digits, '.', '-', '_')",
                       fname, line, q, c);
  return sw_diag_set(diag, SW_EPARSE, "%s:%d: host %s has byte 0x%02x, which a host name may not "
                     "contain", fname, line, q, c);
}

/* One line without its end or comment, split into tokens; fills h.
 * Returns 1 for a host, 0 for a blank line, or an error. */
static int
sw__parse_line(sw_host *h, const char *s, size_t n, const char *fname, int line, sw_diag *diag)
{
  char q[256];
  memset(h, 0, sizeof *h);
  size_t i = 0;
  int have_slots = 0, have_user = 0, first = 1;
  while (1) {
    while (i < n && sw__is_blank((unsigned char)s[i]))
      i++;
    if (i >= n)
      break;
    const char *t = s + i;
    size_t tn = 0;
    while (i < n && !sw__is_blank((unsigned char)s[i])) {
      i++;
      tn++;
    }
    if (first) {
      first = 0;
      if (memchr(t, '=', tn) != NULL)
        return sw_diag_set(diag, SW_EPARSE, "%s:%d: expected a host first, got %s", fname, line,
                           sw__quote(q, sizeof q, t, tn));
      const char *hn = t, *rest = NULL;
      size_t hl = tn, rl = 0;
      if (tn > 0 && t[0] == '[') {
        const char *close = memchr(t, ']', tn);
        if (close == NULL)
          return sw_diag_set(diag, SW_EPARSE, "%s:%d: %s: '[' without ']'", fname, line,
                             sw__quote(q, sizeof q, t, tn));
        hn = t + 1;
        hl = (size_t)(close - hn);
        rest = close + 1;
        rl = tn - (size_t)(rest - t);
        if (hl == 0)
          return sw_diag_set(diag, SW_EPARSE, "%s:%d: empty host name", fname, line);
        if (!sw__valid_ipv6(hn, hl))
          return sw_diag_set(diag, SW_EPARSE, "%s:%d: %s is not an IPv6 address", fname, line,
                             sw__quote(q, sizeof q, t, tn));
        if (rl > 0 && rest[0] != ':')
          return sw_diag_set(diag, SW_EPARSE, "%s:%d: %s: junk after ']'", fname, line,
                             sw__quote(q, sizeof q, t, tn));
      } else {
        const char *colon = memchr(t, ':', tn);
        if (colon != NULL) {
          if (memchr(colon + 1, ':', tn - (size_t)(colon + 1 - t)) != NULL)
            return sw_diag_set(diag, SW_EPARSE,
                               "%s:%d: %s: write an IPv6 address in brackets, \"[ADDR]\" or "
                               "\"[ADDR]:N\"",
                               fname, line, sw__quote(q, sizeof q, t, tn));
          hl = (size_t)(colon - t);
          rest = colon;
          rl = tn - hl;
        }
        if (!sw__valid_plain(hn, hl))
          return sw__host_error(diag, fname, line, hn, hl);
      }
      if (rl > 0) {   /* ":N" */
        if (sw__parse_slots(rest + 1, rl - 1, &h->slots) != 0)
          return sw_diag_set(diag, SW_EPARSE, "%s:%d: %s: slots must be a number in 1..%d",
                             fname, line, sw__quote(q, sizeof q, t, tn), SW_HOSTS_MAX_SLOTS);
        have_slots = 1;
      }
      memcpy(h->name, hn, hl);
      h->name[hl] = '\0';
      continue;
    }
    const char *eq = memchr(t, '=', tn);
    if (eq == NULL)
      return sw_diag_set(diag, SW_EPARSE, "%s:%d: unexpected %s after the host (expected slots=N "
                         "or user=NAME)", fname, line, sw__quote(q, sizeof q, t, tn));
    size_t kl = (size_t)(eq - t), vl = tn - kl - 1;
    const char *v = eq + 1;
    if (kl == 5 && memcmp(t, "slots", 5) == 0) {
      if (have_slots)
        return sw_diag_set(diag, SW_EPARSE, "%s:%d: slots given twice", fname, line);
      if (sw__parse_slots(v, vl, &h->slots) != 0)
        return sw_diag_set(diag, SW_EPARSE, "%s:%d: %s: slots must be a number in 1..%d", fname,
                           line, sw__quote(q, sizeof q, t, tn), SW_HOSTS_MAX_SLOTS);
      have_slots = 1;
    } else if (kl == 4 && memcmp(t, "user", 4) == 0) {
      if (have_user)
        return sw_diag_set(diag, SW_EPARSE, "%s:%d: user given twice", fname, line);
      if (!sw__valid_user_n(v, vl))
        return sw_diag_set(diag, SW_EPARSE,
                           "%s:%d: %s: a user name is 1..63 of letters, digits, '.', '-', '_' "
                           "(not starting with '-')",
                           fname, line, sw__quote(q, sizeof q, t, tn));
      memcpy(h->user, v, vl);
      h->user[vl] = '\0';
      have_user = 1;
    } else {
      return sw_diag_set(diag, SW_EPARSE, "%s:%d: unknown key %s (expected slots or user)", fname,
                         line, sw__quote(q, sizeof q, t, kl));
    }
  }
  if (first)
    return 0;
  if (!have_slots)
    h->slots = 1;
  return 1;
}

int
sw_hosts_parse(sw_host **out, size_t *n, const char *text, size_t len, const char *fname,
               sw_diag *diag)
{
  *out = NULL;
  *n = 0;
  if (fname == NULL)
    fname = "hosts";
  if (len > SW_HOSTS_MAX_FILE)
    return sw_diag_set(diag, SW_ETOOBIG, "%s: larger than %u bytes", fname, SW_HOSTS_MAX_FILE);
  sw_host *hosts = NULL;
  int *lines = NULL;   /* each host's line, for the duplicate error */
  size_t count = 0, cap = 0;
  long workers = 0;
  int line = 0, err = 0;
  size_t off = 0;
  while (off < len) {
    line++;
    const char *s = text + off;
    const char *nl = memchr(s, '\n', len - off);
    size_t ln = nl ? (size_t)(nl - s) : len - off;
    off += ln + (nl ? 1 : 0);
    if (ln > 0 && s[ln - 1] == '\r')
      ln--;
    if (ln > SW_HOSTS_MAX_LINE) {
      err = sw_diag_set(diag, SW_EPARSE, "%s:%d: line longer than %d bytes", fname, line,
                        SW_HOSTS_MAX_LINE);
      goto fail;
    }
    const char *hash = memchr(s, '#', ln);
    if (hash != NULL)
      ln = (size_t)(hash - s);
    for (size_t i = 0; i < ln; i++) {
      unsigned char c = (unsigned char)s[i];
      if ((c < 0x20 && c != '\t') || c == 0x7f) {
        err = sw_diag_set(diag, SW_EPARSE, "%s:%d: control byte 0x%02x", fname, line, c);
        goto fail;
      }
    }
    sw_host h;
    int r = sw__parse_line(&h, s, ln, fname, line, diag);
    if (r < 0) {
      err = r;
      goto fail;
    }
    if (r == 0)
      continue;
    for (size_t k = 0; k < count; k++) {
      if (strcasecmp(hosts[k].name, h.name) == 0) {
        err = sw_diag_set(diag, SW_EPARSE,
                          "%s:%d: host \"%s\" is already listed on line %d (give it more slots "
                          "there)", fname, line, h.name, lines[k]);
        goto fail;
      }
    }
    workers += h.slots;
    if (workers > SW_HOSTS_MAX_WORKERS) {
      err = sw_diag_set(diag, SW_ETOOBIG,
                        "%s:%d: %ld workers in all with this line's %d, more than the %d a run "
                        "may have", fname, line, workers, h.slots, SW_HOSTS_MAX_WORKERS);
      goto fail;
    }
    if (count == SW_HOSTS_MAX_HOSTS) {
      err = sw_diag_set(diag, SW_ETOOBIG, "%s:%d: more than %d hosts", fname, line,
                        SW_HOSTS_MAX_HOSTS);
      goto fail;
    }
    if (count == cap) {
      size_t ncap = cap ? cap * 2 : 16;
      sw_host *nh = realloc(hosts, ncap * sizeof *nh);
      if (nh == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "%s: out of memory", fname);
        goto fail;
      }
      hosts = nh;
      int *nl2 = realloc(lines, ncap * sizeof *nl2);
      if (nl2 == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "%s: out of memory", fname);
        goto fail;
      }
      lines = nl2;
      cap = ncap;
    }
    hosts[count] = h;
    lines[count] = line;
    count++;
  }
  if (count == 0) {
    err = sw_diag_set(diag, SW_EPARSE, "%s: lists no hosts", fname);
    goto fail;
  }
  free(lines);
  *out = hosts;
  *n = count;
  return 0;
fail:
  free(hosts);
  free(lines);
  return err;
}

int
sw_hosts_load(sw_host **out, size_t *n, const char *path, sw_diag *diag)
{
  *out = NULL;
  *n = 0;
  FILE *f;
  /* Regular files only: a FIFO would hang the coordinator before any worker. */
  int oerr = sw_file_open_read(&f, path, "hosts file", diag);
  if (oerr != 0)
    return oerr;
  /* Read one byte past the limit to tell "at the limit" from "over it". */
  char *buf = malloc(SW_HOSTS_MAX_FILE + 1);
  if (buf == NULL) {
    fclose(f);
    return sw_diag_set(diag, SW_ENOMEM, "%s: out of memory", path);
  }
  size_t len = fread(buf, 1, SW_HOSTS_MAX_FILE + 1, f);
  int rerr = ferror(f);
  fclose(f);
  int err;
  if (rerr)
    err = sw_diag_set(diag, SW_EIO, "%s: read error", path);
  else if (len > SW_HOSTS_MAX_FILE)
    err = sw_diag_set(diag, SW_ETOOBIG, "%s: larger than %u bytes", path, SW_HOSTS_MAX_FILE);
  else
    err = sw_hosts_parse(out, n, buf, len, path, diag);
  free(buf);
  return err;
}

void
sw_hosts_free(sw_host *hosts)
{
  free(hosts);
}
