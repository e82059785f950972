/* auth.c: shared-secret challenge-response over libsodium (sw_auth.h). */
#include "sw_auth.h"

#include <stdio.h>
#include <string.h>

#include <sodium.h>

int
sw_auth_init(sw_diag *diag)
{
  /* sodium_init is idempotent and thread-safe: 0 the first time, 1 after. */
  if (sodium_init() < 0)
    return sw_diag_set(diag, SW_EIO, "auth: libsodium failed to initialise");
  return 0;
}

int
sw_auth_nonce(uint8_t out[SW_AUTH_NONCE_SIZE])
{
  int err = sw_auth_init(NULL);
  if (err)
    return err;
  randombytes_buf(out, SW_AUTH_NONCE_SIZE);
  return 0;
}

static const char *
sw__role_name(sw_auth_role role)
{
  switch (role) {
  case SW_AUTH_WORKER: return "worker";
  case SW_AUTH_COORDINATOR: return "coordinator";
  case SW_AUTH_PEER_CONNECTOR: return "peer-connector";
  case SW_AUTH_PEER_ACCEPTOR: return "peer-acceptor";
  }
  return NULL;
}

int
sw_auth_proof(uint8_t out[SW_AUTH_MAC_SIZE], const void *secret, size_t secret_len,
              sw_auth_role role, const uint8_t connector_nonce[SW_AUTH_NONCE_SIZE],
              const uint8_t acceptor_nonce[SW_AUTH_NONCE_SIZE])
{
  int err = sw_auth_init(NULL);
  if (err)
    return err;
  const char *name = sw__role_name(role);
  if (secret == NULL || secret_len == 0 || name == NULL || connector_nonce == NULL ||
      acceptor_nonce == NULL)
    return SW_EINVAL;
  /* A nonce sent back as the other side's would make both proofs over the
   * same pair whoever chose it: refuse it outright. */
  if (sodium_memcmp(connector_nonce, acceptor_nonce, SW_AUTH_NONCE_SIZE) == 0)
    return SW_EINVAL;
  static const unsigned char zero = 0;
  crypto_auth_hmacsha256_state st;
  /* The _init form takes a key of any length (hashed when over 64 bytes).
   * The role ends with a NUL, so no role is a prefix of another's input. */
  if (crypto_auth_hmacsha256_init(&st, secret, secret_len) != 0 ||
      crypto_auth_hmacsha256_update(&st, (const unsigned char *)SW_AUTH_LABEL,
                                    sizeof SW_AUTH_LABEL - 1) != 0 ||
      crypto_auth_hmacsha256_update(&st, (const unsigned char *)name, strlen(name)) != 0 ||
      crypto_auth_hmacsha256_update(&st, &zero, 1) != 0 ||
      crypto_auth_hmacsha256_update(&st, connector_nonce, SW_AUTH_NONCE_SIZE) != 0 ||
      crypto_auth_hmacsha256_update(&st, acceptor_nonce, SW_AUTH_NONCE_SIZE) != 0 ||
      crypto_auth_hmacsha256_final(&st, out) != 0) {
    sodium_memzero(&st, sizeof st);
    return SW_EIO;
  }
  sodium_memzero(&st, sizeof st);
  return 0;
}

int
sw_auth_check(const uint8_t mac[SW_AUTH_MAC_SIZE], const void *secret, size_t secret_len,
              sw_auth_role role, const uint8_t connector_nonce[SW_AUTH_NONCE_SIZE],
              const uint8_t acceptor_nonce[SW_AUTH_NONCE_SIZE])
{
  uint8_t want[SW_AUTH_MAC_SIZE];
  int err = sw_auth_proof(want, secret, secret_len, role, connector_nonce, acceptor_nonce);
  if (err == SW_EINVAL && secret != NULL && secret_len > 0 && sw__role_name(role) != NULL)
    return SW_EAUTH;   /* equal nonces: not a proof */
  if (err)
    return err;
  int same = sodium_memcmp(want, mac, SW_AUTH_MAC_SIZE) == 0;
  sodium_memzero(want, sizeof want);
  return same ? 0 : SW_EAUTH;
}

int
sw_auth_make_secret(char out[SW_AUTH_SECRET_HEX + 1])
{
  uint8_t key[SW_AUTH_SECRET_HEX / 2];
  int err = sw_auth_init(NULL);
  if (err)
    return err;
  randombytes_buf(key, sizeof key);
  sodium_bin2hex(out, SW_AUTH_SECRET_HEX + 1, key, sizeof key);
  sodium_memzero(key, sizeof key);
  return 0;
}

static int
sw__blank(int c)
{
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

int
sw_auth_read_secret(FILE *f, char *buf, size_t cap, sw_diag *diag)
{
  if (buf == NULL || cap < 2)
    return sw_diag_set(diag, SW_EINVAL, "auth: secret buffer too small");
  size_t n = 0;
  int c, any = 0, err = 0;
  /* Byte by byte to the line's end, so nothing after it is consumed and a
   * NUL inside the line is seen rather than silently ending the string. */
  while ((c = getc(f)) != EOF) {
    any = 1;
    if (c == '\n')
      break;
    if (err)
      continue;   /* keep draining the bad line, store nothing more */
    if (n == 0 && sw__blank(c))
      continue;
    if (c == '\0' || ((c < 0x20 || c == 0x7f) && !sw__blank(c))) {
      err = sw_diag_set(diag, SW_EPARSE, "auth: secret has a control byte 0x%02x", c);
      continue;
    }
    if (n + 1 >= cap) {
      err = sw_diag_set(diag, SW_ETOOBIG, "auth: secret longer than %zu bytes", cap - 1);
      continue;
    }
    buf[n++] = (char)c;
  }
  if (ferror(f))
    err = sw_diag_set(diag, SW_EIO, "auth: reading the secret failed");
  else if (!err && !any)
    err = sw_diag_set(diag, SW_EIO, "auth: no secret on input (end of file)");
  while (!err && n > 0 && sw__blank((unsigned char)buf[n - 1]))
    n--;
  if (!err && n == 0)
    err = sw_diag_set(diag, SW_EPARSE, "auth: the secret is empty");
  if (err) {
    sodium_memzero(buf, cap);
    return err;
  }
  buf[n] = '\0';
  return (int)n;
}
