/* hosts.h: the hosts file of `coordinator render|bench --hosts FILE`.
 *
 * One machine per line:
 *
 *   host [slots=N] [user=NAME]     N workers on host (default 1), ssh login NAME
 *   host:N                         the same as `host slots=N`
 *
 * `#` starts a comment anywhere on a line; blank lines are ignored.  A host
 * is a name or IPv4 address of letters, digits, '.', '-' and '_' (not
 * starting with '-' or '.'), or an IPv6 address in brackets ("[::1]",
 * "[fe80::1%eth0]:2").  Host and user go to ssh, so nothing else is allowed
 * in them (no shell metacharacters, no "user@host": say user=NAME).  Slots
 * run 1..SW_HOSTS_MAX_SLOTS; a key may be given once per line.  A host may
 * be listed only once (a repeat is an error naming the earlier line: give
 * it more slots instead), and the slots of the whole file add up to at most
 * SW_HOSTS_MAX_WORKERS (an error naming the line that passes it).  Errors read "FILE:LINE: what is wrong" (SW_EPARSE).
 * Nothing here depends on the rest of the coordinator, so tests/test_hosts.c
 * compiles hosts.c in directly.
 */
#ifndef SW_HOSTS_H
#define SW_HOSTS_H

#include <stddef.h>

#include "sw_cengine.h"
#include "sw_error.h"

#define SW_HOSTS_MAX_FILE (1u << 20)   /* bytes of a hosts file */
#define SW_HOSTS_MAX_LINE 1024         /* bytes of one line, without its end */
#define SW_HOSTS_MAX_SLOTS 256         /* workers on one host */
/* Workers in the whole file: the cluster engine's limit, as for --workers.
 * Each is an ssh process and a connection, so the file may not ask for
 * more than the coordinator can use. */
#define SW_HOSTS_MAX_WORKERS SW_CENGINE_MAX_WORKERS
/* Lines naming a host: each has a slot at least. */
#define SW_HOSTS_MAX_HOSTS SW_HOSTS_MAX_WORKERS

typedef struct sw_host {
  char name[256];   /* host name or address; an IPv6 address without its brackets */
  char user[64];    /* ssh login name, "" for ssh's default */
  int slots;        /* 1..SW_HOSTS_MAX_SLOTS */
} sw_host;

/* Parses text[0..len) (fname names it in errors).  On success *out is a
 * malloc'ed array of *n >= 1 hosts in file order (free it with
 * sw_hosts_free); on failure *out is NULL and *n 0.  A file that names no
 * host is an error. */
int sw_hosts_parse(sw_host **out, size_t *n, const char *text, size_t len, const char *fname,
                   sw_diag *diag);
/* Reads and parses the file at path (at most SW_HOSTS_MAX_FILE bytes). */
int sw_hosts_load(sw_host **out, size_t *n, const char *path, sw_diag *diag);
void sw_hosts_free(sw_host *hosts);   /* accepts NULL */

/* 1 if s is a valid host as the file allows it (without brackets for IPv6)
 * and a valid user name; launch.c checks both again before running ssh. */
int sw_hosts_valid_name(const char *s);
int sw_hosts_valid_user(const char *s);

#endif
