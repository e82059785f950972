/* test_hosts.c: the hosts-file parser of `--hosts FILE`.
 *
 * The parser lives in coordinator/ and the test binaries link only
 * libshearwarp, so this suite compiles coordinator/hosts.c in directly.
 * Every accepted form, comments and blank lines, and every error with its
 * file and line: bad slot counts, junk, shell metacharacters (host and user
 * names go to ssh), empty hosts, overlong lines, unknown keys, duplicates,
 * size limits; and the shipped hosts.example.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_test.h"

#include "hosts.h"

static sw_host *
parse_ok(const char *text, size_t *n)
{
  sw_host *h = NULL;
  sw_diag d = { "" };
  int err = sw_hosts_parse(&h, n, text, strlen(text), "h.txt", &d);
  if (err != 0)
    fail_msg("parse failed (%d): %s\n---\n%s", err, d.msg, text);
  assert_non_null(h);
  return h;
}

/* Fails unless text is refused with SW_EPARSE and a message that starts
 * with `prefix` ("h.txt:LINE:") and contains `part`. */
static void
parse_err(const char *text, const char *prefix, const char *part)
{
  sw_host *h = (sw_host *)1;
  size_t n = 99;
  sw_diag d = { "" };
  int err = sw_hosts_parse(&h, &n, text, strlen(text), "h.txt", &d);
  if (err != SW_EPARSE)
    fail_msg("expected SW_EPARSE, got %d (%s) for:\n%s", err, d.msg, text);
  assert_null(h);
  assert_int_equal(n, 0);
  if (strncmp(d.msg, prefix, strlen(prefix)) != 0 || strstr(d.msg, part) == NULL)
    fail_msg("message \"%s\" lacks \"%s\" ... \"%s\"", d.msg, prefix, part);
}

static void
test_forms(void **state)
{
  (void)state;
  size_t n;
  sw_host *h = parse_ok("alpha\n"
                        "beta slots=2\n"
                        "gamma:4\n"
                        "delta user=viz\n"
                        "eps user=a.b-c_d slots=200\n"
                        "zeta slots=3 user=x\n"
                        "10.0.0.7\n"
                        "10.0.0.8:2 user=root\n"
                        "[::1]\n"
                        "[fe80::1%eth0]:3\n"
                        "lab_ws-9.cs.example.edu",
                        &n);
  assert_int_equal(n, 11);
  const struct { const char *name, *user; int slots; } want[] = {
    { "alpha", "", 1 },    { "beta", "", 2 },        { "gamma", "", 4 },
    { "delta", "viz", 1 }, { "eps", "a.b-c_d", 200 }, { "zeta", "x", 3 },
    { "10.0.0.7", "", 1 }, { "10.0.0.8", "root", 2 }, { "::1", "", 1 },
    { "fe80::1%eth0", "", 3 }, { "lab_ws-9.cs.example.edu", "", 1 },
  };
  for (size_t i = 0; i < n; i++) {
    assert_string_equal(h[i].name, want[i].name);
    assert_string_equal(h[i].user, want[i].user);
    assert_int_equal(h[i].slots, want[i].slots);
  }
  sw_hosts_free(h);
}

static void
test_comments_and_blanks(void **state)
{
  (void)state;
  size_t n;
  sw_host *h = parse_ok("# a comment line\n"
                        "\n"
                        "   \t  \n"
                        "  alpha   # trailing comment\n"
                        "beta slots=2# comment touching the value\n"
                        "#gamma\n"
                        "gamma:2#x\r\n"
                        "\tdelta\tuser=u\t\n"
                        "   # indented comment\n",
                        &n);
  assert_int_equal(n, 4);
  assert_string_equal(h[0].name, "alpha");
  assert_int_equal(h[1].slots, 2);
  assert_string_equal(h[2].name, "gamma");
  assert_int_equal(h[2].slots, 2);
  assert_string_equal(h[3].user, "u");
  sw_hosts_free(h);
}

static void
test_slot_errors(void **state)
{
  (void)state;
  parse_err("a\nb slots=0\n", "h.txt:2:", "1..256");
  parse_err("a slots=257\n", "h.txt:1:", "1..256");
  parse_err("a:0\n", "h.txt:1:", "1..256");
  parse_err("\n\na:257\n", "h.txt:3:", "1..256");
  parse_err("a slots=two\n", "h.txt:1:", "slots");
  parse_err("a slots=-1\n", "h.txt:1:", "slots");
  parse_err("a slots=+1\n", "h.txt:1:", "slots");
  parse_err("a slots=\n", "h.txt:1:", "slots");
  parse_err("a slots=99999999999999999999\n", "h.txt:1:", "slots");
  parse_err("a:\n", "h.txt:1:", "slots");
  parse_err("a:2x\n", "h.txt:1:", "slots");
  parse_err("a slots=1 slots=2\n", "h.txt:1:", "twice");
  parse_err("a:2 slots=2\n", "h.txt:1:", "twice");
  parse_err("a user=x user=y\n", "h.txt:1:", "twice");
}

static void
test_junk_and_keys(void **state)
{
  (void)state;
  parse_err("a b\n", "h.txt:1:", "unexpected \"b\"");
  parse_err("a slots=2 junk\n", "h.txt:1:", "unexpected \"junk\"");
  parse_err("a\n b\n c d\n", "h.txt:3:", "unexpected");
  parse_err("a port=22\n", "h.txt:1:", "unknown key \"port\"");
  parse_err("a Slots=2\n", "h.txt:1:", "unknown key");
  parse_err("slots=2\n", "h.txt:1:", "expected a host first");
  parse_err("a user=\n", "h.txt:1:", "user name");
  parse_err("a user=-oProxyCommand\n", "h.txt:1:", "user name");
  parse_err("a user=b;c\n", "h.txt:1:", "user name");
  parse_err("root@a\n", "h.txt:1:", "user=NAME");
  parse_err("a\x01\n", "h.txt:1:", "control byte 0x01");
  const char nul[] = "a\n\0b\n";
  sw_host *h = NULL;
  size_t n;
  sw_diag d = { "" };
  assert_int_equal(sw_hosts_parse(&h, &n, nul, sizeof nul - 1, "h.txt", &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "h.txt:2: control byte 0x00"));
}

static void
test_shell_metacharacters(void **state)
{
  (void)state;
  const char *bad[] = { "a;rm", "a|b", "a&b", "a$b", "a`id`", "$(id)", "a'b", "a\"b",
                        "a\\b", "a>b", "a<b", "a*", "a?", "a(b)", "a{b}", "a!b", "a~b",
                        "a,b", "a/b" };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char text[64];
    snprintf(text, sizeof text, "ok\n%s slots=2\n", bad[i]);
    parse_err(text, "h.txt:2:", "may not contain");
  }
  parse_err("-oProxyCommand=x\n", "h.txt:1:", "expected a host first");
  parse_err("-a\n", "h.txt:1:", "may not start with '-'");
  parse_err(".a\n", "h.txt:1:", "may not start with '.'");
  parse_err("a\xc3\xa9\n", "h.txt:1:", "byte 0xc3");
  parse_err("[::1;x]\n", "h.txt:1:", "not an IPv6 address");
  parse_err("[fe80::1%e;x]\n", "h.txt:1:", "not an IPv6 address");
}

static void
test_empty_hosts(void **state)
{
  (void)state;
  parse_err("a\n:4\n", "h.txt:2:", "empty host");
  parse_err("[]\n", "h.txt:1:", "empty host");
  parse_err("[]:2\n", "h.txt:1:", "empty host");
  parse_err("", "h.txt:", "lists no hosts");
  parse_err("# only comments\n\n", "h.txt:", "lists no hosts");
  parse_err("[::1\n", "h.txt:1:", "without ']'");
  parse_err("[::1]x\n", "h.txt:1:", "junk after ']'");
  parse_err("[::1]:0\n", "h.txt:1:", "1..256");
  parse_err("[nothex]\n", "h.txt:1:", "not an IPv6 address");
  parse_err("::1\n", "h.txt:1:", "in brackets");
  parse_err("fe80::1:2\n", "h.txt:1:", "in brackets");
}

static void
test_duplicates(void **state)
{
  (void)state;
  parse_err("a\nb\n\nA slots=2\n", "h.txt:4:", "already listed on line 1");
  parse_err("[::1]\n[::1]:2\n", "h.txt:2:", "already listed on line 1");
}

static void
test_limits(void **state)
{
  (void)state;
  /* A line at the limit is fine (a comment pads it), one byte over is not. */
  char *text = malloc(SW_HOSTS_MAX_LINE + 16);
  assert_non_null(text);
  strcpy(text, "a #");
  size_t n = strlen(text);
  memset(text + n, 'x', SW_HOSTS_MAX_LINE - n);
  text[SW_HOSTS_MAX_LINE] = '\n';
  text[SW_HOSTS_MAX_LINE + 1] = '\0';
  size_t count;
  sw_host *h = parse_ok(text, &count);
  assert_int_equal(count, 1);
  sw_hosts_free(h);
  memmove(text + 2, text, SW_HOSTS_MAX_LINE + 2);
  memcpy(text, "b\n", 2);
  text[2 + SW_HOSTS_MAX_LINE] = 'x';
  text[2 + SW_HOSTS_MAX_LINE + 1] = '\n';
  text[2 + SW_HOSTS_MAX_LINE + 2] = '\0';
  parse_err(text, "h.txt:2:", "line longer than 1024 bytes");
  free(text);

  /* A 254-character host name is too long for DNS (and for ssh). */
  char name[300];
  memset(name, 'h', 254);
  strcpy(name + 254, "\n");
  parse_err(name, "h.txt:1:", "longer than 253");

  /* More than the size limit is refused before parsing. */
  sw_diag d = { "" };
  assert_int_equal(sw_hosts_parse(&h, &count, "a", (size_t)SW_HOSTS_MAX_FILE + 1, "big", &d),
                   SW_ETOOBIG);
  const char *path = sw_test_tmp_path(".hosts");
  size_t big = (size_t)SW_HOSTS_MAX_FILE + 1;
  char *blob = malloc(big);
  assert_non_null(blob);
  memset(blob, '#', big);
  sw_test_write_file(path, blob, big);
  assert_int_equal(sw_hosts_load(&h, &count, path, &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "larger than"));
  remove(path);
  free(blob);

  /* Too many hosts. */
  size_t cap = (size_t)(SW_HOSTS_MAX_HOSTS + 1) * 12 + 1;
  char *many = malloc(cap);
  assert_non_null(many);
  size_t off = 0;
  for (int i = 0; i <= SW_HOSTS_MAX_HOSTS; i++)
    off += (size_t)snprintf(many + off, cap - off, "h%d\n", i);
  assert_int_equal(sw_hosts_parse(&h, &count, many, off, "many", &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "many:257: 257 workers in all"));
  free(many);

  /* Too many workers: the line where the total passes 256 is named (ten
   * lines of 64 launched 640 ssh processes before). */
  char ten[256];
  off = 0;
  for (int i = 0; i < 10; i++)
    off += (size_t)snprintf(ten + off, sizeof ten - off, "h%d:64\n", i);
  assert_int_equal(sw_hosts_parse(&h, &count, ten, off, "ten", &d), SW_ETOOBIG);
  assert_null(h);
  assert_non_null(strstr(d.msg, "ten:5: 320 workers in all"));
  assert_non_null(strstr(d.msg, "256"));
  /* Exactly 256 in all is a run's full size. */
  h = parse_ok("a:256\n", &count);
  assert_int_equal(h[0].slots, 256);
  sw_hosts_free(h);
  h = parse_ok("# full\na:200\nb slots=55\nc\n", &count);
  assert_int_equal(count, 3);
  sw_hosts_free(h);
  const char *over = "a:200\nb slots=55\nc\nd\n";
  assert_int_equal(sw_hosts_parse(&h, &count, over, strlen(over), "h.txt", &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "h.txt:4: 257 workers in all"));
}

static void
test_load(void **state)
{
  (void)state;
  sw_host *h = NULL;
  size_t n = 0;
  sw_diag d = { "" };
  /* hosts.example at the top of the repository (the tests run from there). */
  int err = sw_hosts_load(&h, &n, "hosts.example", &d);
  if (err != 0)
    fail_msg("hosts.example: %s", d.msg);
  assert_int_equal(n, 4);
  assert_string_equal(h[0].name, "lab-ws01");
  assert_int_equal(h[0].slots, 1);
  assert_int_equal(h[1].slots, 2);
  assert_int_equal(h[2].slots, 4);
  assert_string_equal(h[3].name, "render-box");
  assert_string_equal(h[3].user, "viz");
  assert_int_equal(h[3].slots, 8);
  sw_hosts_free(h);

  const char *path = sw_test_tmp_path(".hosts");
  const char *text = "good\nbad;host\n";
  sw_test_write_file(path, text, strlen(text));
  assert_int_equal(sw_hosts_load(&h, &n, path, &d), SW_EPARSE);
  char want[4200];
  snprintf(want, sizeof want, "%s:2:", path);
  assert_true(strncmp(d.msg, want, strlen(want)) == 0);
  assert_null(h);
  remove(path);
  assert_int_equal(sw_hosts_load(&h, &n, path, &d), SW_ENOTFOUND);
  sw_hosts_free(NULL);
}

static void
test_valid_helpers(void **state)
{
  (void)state;
  assert_true(sw_hosts_valid_name("lab-ws01"));
  assert_true(sw_hosts_valid_name("10.1.2.3"));
  assert_true(sw_hosts_valid_name("::1"));
  assert_false(sw_hosts_valid_name(""));
  assert_false(sw_hosts_valid_name("-x"));
  assert_false(sw_hosts_valid_name("a b"));
  assert_false(sw_hosts_valid_name("a;b"));
  assert_false(sw_hosts_valid_name("::g"));
  assert_true(sw_hosts_valid_user("viz"));
  assert_false(sw_hosts_valid_user(""));
  assert_false(sw_hosts_valid_user("-l"));
  assert_false(sw_hosts_valid_user("a$b"));
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_forms),
    cmocka_unit_test(test_comments_and_blanks),
    cmocka_unit_test(test_slot_errors),
    cmocka_unit_test(test_junk_and_keys),
    cmocka_unit_test(test_shell_metacharacters),
    cmocka_unit_test(test_empty_hosts),
    cmocka_unit_test(test_duplicates),
    cmocka_unit_test(test_limits),
    cmocka_unit_test(test_load),
    cmocka_unit_test(test_valid_helpers),
  };
  return cmocka_run_group_tests_name("hosts file", tests, NULL, NULL);
}
