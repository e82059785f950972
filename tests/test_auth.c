/* test_auth.c: the shared-secret challenge-response (sw_auth.h): known
 * answers, wrong secret, nonce, name or answer, fresh nonces and secrets, and
 * reading a secret line from a worker's standard input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <ctype.h>
#include <stdio.h>
#include <string.h>

#include "sw_test.h"
#include "sw_auth.h"

static const char *const hex_secret =
    "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

static void
fixed_nonce(uint8_t nonce[SW_AUTH_NONCE_SIZE])
{
  for (int i = 0; i < SW_AUTH_NONCE_SIZE; i++)
    nonce[i] = (uint8_t)i;
}

static void
to_hex(const uint8_t *p, size_t n, char *out)
{
  for (size_t i = 0; i < n; i++)
    sprintf(out + 2 * i, "%02x", p[i]);
}

/* Answers computed independently (Python's hmac module) pin the wire format:
 * HMAC-SHA256(secret, nonce || "shearwarp-auth-v1" || name). */
static void
test_known_answer(void **state)
{
  (void)state;
  uint8_t nonce[SW_AUTH_NONCE_SIZE], mac[SW_AUTH_MAC_SIZE];
  char hex[2 * SW_AUTH_MAC_SIZE + 1];
  fixed_nonce(nonce);
  assert_int_equal(sw_auth_response(mac, hex_secret, strlen(hex_secret), nonce, "worker-1"), 0);
  to_hex(mac, sizeof mac, hex);
  assert_string_equal(hex, "a3ef057dbfba7b6821a9c412f48f46e8a86dd7e6b9ba5f95273ae6158ba66c8a");

  /* A key longer than SHA-256's block is hashed first, as HMAC specifies. */
  char longkey[100];
  memset(longkey, 'k', sizeof longkey);
  assert_int_equal(sw_auth_response(mac, longkey, sizeof longkey, nonce, "worker-1"), 0);
  to_hex(mac, sizeof mac, hex);
  assert_string_equal(hex, "81d1f9770e8dd0044733ab6835185dc86df1ef6e7921559a554c2425485bcf39");
}

static void
test_verify(void **state)
{
  (void)state;
  uint8_t nonce[SW_AUTH_NONCE_SIZE], other[SW_AUTH_NONCE_SIZE], mac[SW_AUTH_MAC_SIZE];
  size_t slen = strlen(hex_secret);
  assert_int_equal(sw_auth_nonce(nonce), 0);
  assert_int_equal(sw_auth_response(mac, hex_secret, slen, nonce, "lab-pc-3"), 0);
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen, nonce, "lab-pc-3"), 0);

  /* Wrong secret: another one, one byte changed, a prefix. */
  assert_int_equal(sw_auth_verify(mac, "wrong", 5, nonce, "lab-pc-3"), SW_EAUTH);
  char bad[65];
  memcpy(bad, hex_secret, sizeof bad);
  bad[63] ^= 1;
  assert_int_equal(sw_auth_verify(mac, bad, slen, nonce, "lab-pc-3"), SW_EAUTH);
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen - 1, nonce, "lab-pc-3"), SW_EAUTH);
  /* Wrong nonce (a replayed answer to an old challenge). */
  memcpy(other, nonce, sizeof other);
  other[0] ^= 0x80;
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen, other, "lab-pc-3"), SW_EAUTH);
  /* Wrong name: another worker cannot reuse this answer. */
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen, nonce, "lab-pc-4"), SW_EAUTH);
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen, nonce, "lab-pc-3x"), SW_EAUTH);
  assert_int_equal(sw_auth_verify(mac, hex_secret, slen, nonce, ""), SW_EAUTH);
  /* A tampered answer, in any byte. */
  for (int i = 0; i < SW_AUTH_MAC_SIZE; i++) {
    uint8_t t[SW_AUTH_MAC_SIZE];
    memcpy(t, mac, sizeof t);
    t[i] ^= 0x01;
    assert_int_equal(sw_auth_verify(t, hex_secret, slen, nonce, "lab-pc-3"), SW_EAUTH);
  }
  /* No secret is not a secret. */
  assert_int_equal(sw_auth_response(mac, hex_secret, 0, nonce, "x"), SW_EINVAL);
}

static void
test_nonce_fresh(void **state)
{
  (void)state;
  uint8_t a[SW_AUTH_NONCE_SIZE], b[SW_AUTH_NONCE_SIZE], zero[SW_AUTH_NONCE_SIZE] = { 0 };
  assert_int_equal(sw_auth_nonce(a), 0);
  assert_int_equal(sw_auth_nonce(b), 0);
  assert_memory_not_equal(a, b, sizeof a);
  assert_memory_not_equal(a, zero, sizeof a);
}

static void
test_make_secret(void **state)
{
  (void)state;
  char a[SW_AUTH_SECRET_HEX + 1], b[SW_AUTH_SECRET_HEX + 1];
  assert_int_equal(sw_auth_make_secret(a), 0);
  assert_int_equal(sw_auth_make_secret(b), 0);
  assert_int_equal(strlen(a), 64);
  for (int i = 0; i < 64; i++)
    assert_true(isxdigit((unsigned char)a[i]) && !isupper((unsigned char)a[i]));
  assert_string_not_equal(a, b);
}

/* Reads a secret from `len` bytes of `text` (which may hold NULs). */
static int
read_from(const char *text, size_t len, char *buf, size_t cap, int *next)
{
  FILE *f = fmemopen((void *)(uintptr_t)text, len, "r");
  assert_non_null(f);
  sw_diag d = { "" };
  int r = sw_auth_read_secret(f, buf, cap, &d);
  if (next)
    *next = getc(f);
  fclose(f);
  return r;
}

static void
test_read_secret(void **state)
{
  (void)state;
  char buf[128];
  int next;
  const char t1[] = "  \t0123abcd \r\nnext line";
  assert_int_equal(read_from(t1, sizeof t1 - 1, buf, sizeof buf, &next), 8);
  assert_string_equal(buf, "0123abcd");
  assert_int_equal(next, 'n');   /* only one line is consumed */

  const char t2[] = "no-newline";
  assert_int_equal(read_from(t2, sizeof t2 - 1, buf, sizeof buf, NULL), 10);
  assert_string_equal(buf, "no-newline");

  /* A made secret round-trips. */
  char s[SW_AUTH_SECRET_HEX + 2];
  assert_int_equal(sw_auth_make_secret(s), 0);
  strcat(s, "\n");
  assert_int_equal(read_from(s, strlen(s), buf, sizeof buf, NULL), 64);
  assert_memory_equal(buf, s, 64);

  /* Exactly cap - 1 bytes fit; one more does not. */
  char exact[9] = "12345678";
  assert_int_equal(read_from(exact, 8, buf, 9, NULL), 8);
  assert_int_equal(read_from(exact, 8, buf, 8, NULL), SW_ETOOBIG);

  assert_int_equal(read_from("", 0, buf, sizeof buf, NULL), SW_EIO);
  assert_int_equal(read_from("\n", 1, buf, sizeof buf, NULL), SW_EPARSE);
  assert_int_equal(read_from("  \t \r\n", 6, buf, sizeof buf, NULL), SW_EPARSE);
  const char nul[] = "abc\0def\n";
  assert_int_equal(read_from(nul, sizeof nul - 1, buf, sizeof buf, NULL), SW_EPARSE);
  assert_int_equal(read_from("ab\x1b[2Jcd\n", 9, buf, sizeof buf, NULL), SW_EPARSE);
  assert_int_equal(read_from("abc", 3, buf, 1, NULL), SW_EINVAL);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_known_answer),
    cmocka_unit_test(test_verify),
    cmocka_unit_test(test_nonce_fresh),
    cmocka_unit_test(test_make_secret),
    cmocka_unit_test(test_read_secret),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
