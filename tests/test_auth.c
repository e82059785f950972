/* test_auth.c: the shared-secret mutual proofs (sw_auth.h): known answers
 * per role, wrong secret, nonce, role or proof, fresh nonces and secrets, and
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

static void
two_nonces(uint8_t cn[SW_AUTH_NONCE_SIZE], uint8_t an[SW_AUTH_NONCE_SIZE])
{
  fixed_nonce(cn);
  for (int i = 0; i < SW_AUTH_NONCE_SIZE; i++)
    an[i] = (uint8_t)(32 + i);
}

/* Proofs computed independently (Python's hmac module) pin the wire format:
 * HMAC-SHA256(secret, "shearwarp-auth-v2" || role || 0 || connector nonce ||
 * acceptor nonce), one per role. */
static void
test_known_answer(void **state)
{
  (void)state;
  static const struct { sw_auth_role role; const char *hex; } want[] = {
    { SW_AUTH_WORKER, "424fb13b08d64752363e3de02375a1c67df6871e80eb7cc718834d72e3041f39" },
    { SW_AUTH_COORDINATOR, "40422ed9d3b7bd6e1f95e9fe2fd5aadbb43ea870e25469e5f318795200df46ab" },
    { SW_AUTH_PEER_CONNECTOR,
      "355d036e7b6b39482e3334c7e3b92e90ff82e00c062512ebea3e5a7f7f305679" },
    { SW_AUTH_PEER_ACCEPTOR,
      "16220e39ba35f69bc92bdaeb3b4a420631c4d2fc0b95da9e7845dab3a22e0617" },
  };
  uint8_t cn[SW_AUTH_NONCE_SIZE], an[SW_AUTH_NONCE_SIZE], mac[SW_AUTH_MAC_SIZE];
  char hex[2 * SW_AUTH_MAC_SIZE + 1];
  two_nonces(cn, an);
  for (size_t i = 0; i < sizeof want / sizeof want[0]; i++) {
    assert_int_equal(sw_auth_proof(mac, hex_secret, strlen(hex_secret), want[i].role, cn, an), 0);
    to_hex(mac, sizeof mac, hex);
    assert_string_equal(hex, want[i].hex);
  }
  /* A key longer than SHA-256's block is hashed first, as HMAC specifies. */
  char longkey[100];
  memset(longkey, 'k', sizeof longkey);
  assert_int_equal(sw_auth_proof(mac, longkey, sizeof longkey, SW_AUTH_WORKER, cn, an), 0);
  to_hex(mac, sizeof mac, hex);
  assert_string_equal(hex, "cda54940b918d58cc05651c500160584f574aa938a460d2b5ab43d42ec40e128");
}

static const sw_auth_role all_roles[] = { SW_AUTH_WORKER, SW_AUTH_COORDINATOR,
                                          SW_AUTH_PEER_CONNECTOR, SW_AUTH_PEER_ACCEPTOR };

static void
test_verify(void **state)
{
  (void)state;
  uint8_t cn[SW_AUTH_NONCE_SIZE], an[SW_AUTH_NONCE_SIZE], other[SW_AUTH_NONCE_SIZE];
  uint8_t mac[SW_AUTH_MAC_SIZE];
  size_t slen = strlen(hex_secret);
  assert_int_equal(sw_auth_nonce(cn), 0);
  assert_int_equal(sw_auth_nonce(an), 0);
  assert_int_equal(sw_auth_proof(mac, hex_secret, slen, SW_AUTH_WORKER, cn, an), 0);
  assert_int_equal(sw_auth_check(mac, hex_secret, slen, SW_AUTH_WORKER, cn, an), 0);

  /* Wrong secret: another one, one byte changed, a prefix. */
  assert_int_equal(sw_auth_check(mac, "wrong", 5, SW_AUTH_WORKER, cn, an), SW_EAUTH);
  char bad[65];
  memcpy(bad, hex_secret, sizeof bad);
  bad[63] ^= 1;
  assert_int_equal(sw_auth_check(mac, bad, slen, SW_AUTH_WORKER, cn, an), SW_EAUTH);
  assert_int_equal(sw_auth_check(mac, hex_secret, slen - 1, SW_AUTH_WORKER, cn, an), SW_EAUTH);
  /* Either nonce changed (a replayed proof), or the two swapped. */
  memcpy(other, cn, sizeof other);
  other[0] ^= 0x80;
  assert_int_equal(sw_auth_check(mac, hex_secret, slen, SW_AUTH_WORKER, other, an), SW_EAUTH);
  assert_int_equal(sw_auth_check(mac, hex_secret, slen, SW_AUTH_WORKER, cn, other), SW_EAUTH);
  assert_int_equal(sw_auth_check(mac, hex_secret, slen, SW_AUTH_WORKER, an, cn), SW_EAUTH);
  /* A tampered proof, in any byte. */
  for (int i = 0; i < SW_AUTH_MAC_SIZE; i++) {
    uint8_t t[SW_AUTH_MAC_SIZE];
    memcpy(t, mac, sizeof t);
    t[i] ^= 0x01;
    assert_int_equal(sw_auth_check(t, hex_secret, slen, SW_AUTH_WORKER, cn, an), SW_EAUTH);
  }
  /* No secret is not a secret; no such role; a nonce sent back as the
   * other side's is refused, both to prove and to check. */
  assert_int_equal(sw_auth_proof(mac, hex_secret, 0, SW_AUTH_WORKER, cn, an), SW_EINVAL);
  assert_int_equal(sw_auth_proof(mac, hex_secret, slen, (sw_auth_role)9, cn, an), SW_EINVAL);
  assert_int_equal(sw_auth_proof(mac, hex_secret, slen, SW_AUTH_WORKER, cn, cn), SW_EINVAL);
  assert_int_equal(sw_auth_check(mac, hex_secret, slen, SW_AUTH_WORKER, cn, cn), SW_EAUTH);
}

/* No role's proof passes as another's, over any of the nonce pairs a
 * reflection could use: the proof a party is made to give for its own role
 * is never what any other role's check wants. */
static void
test_roles_distinct(void **state)
{
  (void)state;
  size_t slen = strlen(hex_secret);
  uint8_t n1[SW_AUTH_NONCE_SIZE], n2[SW_AUTH_NONCE_SIZE];
  assert_int_equal(sw_auth_nonce(n1), 0);
  assert_int_equal(sw_auth_nonce(n2), 0);
  const uint8_t *pairs[2][2] = { { n1, n2 }, { n2, n1 } };
  for (size_t a = 0; a < 4; a++) {
    for (int pa = 0; pa < 2; pa++) {
      uint8_t mac[SW_AUTH_MAC_SIZE];
      assert_int_equal(sw_auth_proof(mac, hex_secret, slen, all_roles[a], pairs[pa][0],
                                     pairs[pa][1]), 0);
      for (size_t b = 0; b < 4; b++)
        for (int pb = 0; pb < 2; pb++) {
          int want = (a == b && pa == pb) ? 0 : SW_EAUTH;
          assert_int_equal(sw_auth_check(mac, hex_secret, slen, all_roles[b], pairs[pb][0],
                                         pairs[pb][1]), want);
        }
    }
  }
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
    cmocka_unit_test(test_roles_distinct),
    cmocka_unit_test(test_nonce_fresh),
    cmocka_unit_test(test_make_secret),
    cmocka_unit_test(test_read_secret),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
