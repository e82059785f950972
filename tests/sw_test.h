/* sw_test.h: helpers shared by the cmocka test suites.
 *
 * Include after <cmocka.h>'s prerequisites (stdarg, stddef, setjmp, stdint).
 */
#ifndef SW_TEST_H
#define SW_TEST_H

#include <stddef.h>
#include <stdint.h>

/* The real-scan folder: $SHEARWARP_DATA, else ../shared/data beside the
 * repository; NULL when it does not exist. */
const char *sw_test_data_dir(void);

/* Full path of NAME inside the data folder, in a static buffer; when the
 * folder is absent the calling test is skipped, except under CI=true, where
 * it fails (CI must have the data). */
const char *sw_test_data_path(const char *name);

/* A fresh temporary file path (under $TMPDIR or /tmp) ending in `suffix`,
 * in a static rotating buffer; the caller removes the file. */
const char *sw_test_tmp_path(const char *suffix);

struct sw_image;
/* img has ref's shape and pixels: bit for bit when tol is 0, else each
 * within tol; fails the test otherwise. */
void sw_test_expect_image(const struct sw_image *ref, const struct sw_image *img, double tol);

struct sw_tf;
/* A transfer function parsed from text (named "test.tf" in errors); fails
 * the test when it does not parse.  The caller frees it (sw_tf_free). */
struct sw_tf *sw_test_tf(const char *text);

struct sw_enc_row;
/* A row's columns in the wire's interleaved order, whatever its layout:
 * column c's 2 * depth sides at [c * 2 * depth + side] of codes, and of
 * norm and glen when they are not NULL (r->ncols * 2 * depth each). */
void sw_test_row_cols(const struct sw_enc_row *r, int depth, uint16_t *codes, uint16_t *norm,
                      uint8_t *glen);
/* Fails the test unless rows a (of an encoding of depth da) and b (depth
 * db), of the same runs, read the same columns: codes, and directions and
 * lengths when grad is set. */
void sw_test_row_cols_equal(const struct sw_enc_row *a, int da, const struct sw_enc_row *b,
                            int db, int grad);

/* Writes len bytes to path; fails the test on error. */
void sw_test_write_file(const char *path, const void *data, size_t len);

#endif
