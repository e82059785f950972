/* test_clinical.c: DICOM series and NIfTI files read back against the same
 * volume as NRRD (voxels, frame and image bit for bit), hostile series, the
 * patient frame (marker voxels land where an anterior view shows them, for
 * every format, flipped, permuted and oblique), and window/level.  The
 * series and files are written here from a shared scan (headsq) with the
 * same libraries the readers use, so nothing comes from outside. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sw_dicom.h"
#include "sw_nifti.h"
#include "sw_orient.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_test.h"

/* ---- helpers --------------------------------------------------------------- */

static sw_volume *
load_ok(const char *spec)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  if (sw_volume_load(&v, spec, NULL, &d) != 0)
    fail_msg("%s: %s", spec, d.msg);
  return v;
}

static void
load_fails(const char *spec, const char *needle)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  int rc = sw_volume_load(&v, spec, NULL, &d);
  if (rc == 0)
    fail_msg("%s loaded; expected an error with '%s'", spec, needle);
  assert_null(v);
  if (strstr(d.msg, needle) == NULL)
    fail_msg("error '%s' lacks '%s'", d.msg, needle);
}

/* A fresh empty folder. */
static const char *
tmp_dir(void)
{
  const char *p = sw_test_tmp_path(".d");
  assert_int_equal(mkdir(p, 0700), 0);
  return p;
}

static void
rm_dir(const char *dir)
{
  DIR *dp = opendir(dir);
  if (dp == NULL)
    return;
  struct dirent *e;
  char p[4096];
  while ((e = readdir(dp)) != NULL) {
    if (e->d_name[0] == '.')
      continue;
    snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
    remove(p);
  }
  closedir(dp);
  rmdir(dir);
}

/* Writes vol as an attached raw NRRD, with `space` and directions when it
 * is oriented, else with spacings only. */
static void
write_nrrd(const char *path, const sw_volume *v)
{
  static const char *types[] = { "", "uint8", "int16", "uint16", "float" };
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  fprintf(f, "NRRD0004\ntype: %s\ndimension: 3\nsizes: %zu %zu %zu\nendian: little\n"
          "encoding: raw\n", types[v->type], v->dims[0], v->dims[1], v->dims[2]);
  if (v->oriented) {
    fprintf(f, "space: left-posterior-superior\nspace directions:");
    for (int n = 0; n < 3; n++)
      fprintf(f, " (%.17g,%.17g,%.17g)", v->dir[n][0] * v->spacing[n],
              v->dir[n][1] * v->spacing[n], v->dir[n][2] * v->spacing[n]);
    fprintf(f, "\nspace origin: (%.17g,%.17g,%.17g)\n", v->origin[0], v->origin[1], v->origin[2]);
  } else {
    fprintf(f, "spacings: %.17g %.17g %.17g\n", v->spacing[0], v->spacing[1], v->spacing[2]);
  }
  fputc('\n', f);
  assert_int_equal(fwrite(v->data, sw_scalar_size(v->type), v->nvoxels, f), v->nvoxels);
  assert_int_equal(fclose(f), 0);
}

/* The same voxels, type, spacing and frame. */
static void
assert_same_volume(const sw_volume *a, const sw_volume *b)
{
  for (int i = 0; i < 3; i++)
    assert_int_equal(a->dims[i], b->dims[i]);
  assert_int_equal(a->type, b->type);
  assert_memory_equal(a->data, b->data, a->nvoxels * sw_scalar_size(a->type));
  for (int i = 0; i < 3; i++)
    if (fabs(a->spacing[i] - b->spacing[i]) > 1e-5 * a->spacing[i])
      fail_msg("spacing %d: %.9g vs %.9g", i, a->spacing[i], b->spacing[i]);
  assert_int_equal(a->oriented, b->oriented);
  for (int n = 0; n < 3 && a->oriented; n++)
    for (int c = 0; c < 3; c++) {
      if (fabs(a->dir[n][c] - b->dir[n][c]) > 1e-6)
        fail_msg("dir[%d][%d]: %.9g vs %.9g", n, c, a->dir[n][c], b->dir[n][c]);
      if (fabs(a->origin[c] - b->origin[c]) > 1e-3)
        fail_msg("origin[%d]: %.9g vs %.9g", c, a->origin[c], b->origin[c]);
    }
}

static sw_image *
render(const sw_volume *v, const sw_tf *tf, double az, double el, int size, int reference)
{
  sw_view view = { az, el, size, size, 1.0 };
  sw_image *img = NULL;
  sw_diag d = { "" };
  if (reference) {
    sw_raycast_opts ro = { 0.25, 0.0, 0, 0, 0 };
    if (sw_raycast_render(&img, v, tf, &view, &ro, &d) != 0)
      fail_msg("reference: %s", d.msg);
    return img;
  }
  sw_renderer *r = NULL;
  sw_render_opts o = { .stop_alpha = 1.0 };
  if (sw_renderer_create(&r, v, tf, &o, &d) != 0 || sw_renderer_render(r, &view, &img, &d) != 0)
    fail_msg("shear-warp: %s", d.msg);
  sw_renderer_free(r);
  return img;
}

static void
assert_same_image(const sw_image *a, const sw_image *b)
{
  assert_int_equal(a->width, b->width);
  assert_int_equal(a->height, b->height);
  assert_int_equal(a->channels, b->channels);
  assert_memory_equal(a->px, b->px,
                      (size_t)a->width * a->height * a->channels * sizeof *a->px);
}

/* headsq with distinct x and y spacings (so a swap of Pixel Spacing's two
 * values shows; exact in float32, as NIfTI-1 stores them), turned half a
 * turn about the long axis (right-handed, as a DICOM series always is), its
 * origin off the centre. */
static sw_volume *
headsq_oriented(void)
{
  sw_volume *v = load_ok(sw_test_data_path("headsq.nhdr"));
  double axes[3][3] = { { -0.75, 0, 0 }, { 0, -1.25, 0 }, { 0, 0, 1.5 } };
  double origin[3] = { 40.5, -20.25, 100 };
  sw_diag d;
  if (sw_orient_set(v, axes, origin, &d) != 0)
    fail_msg("%s", d.msg);
  return v;
}

/* The NRRD of v, read back: the reference every other format is held to. */
static sw_volume *
as_nrrd(const sw_volume *v)
{
  const char *p = sw_test_tmp_path(".nrrd");
  write_nrrd(p, v);
  sw_volume *n = load_ok(p);
  remove(p);
  assert_same_volume(v, n);
  return n;
}

/* The same image, bit for bit, from two volumes. */
static void
assert_same_render(const sw_volume *a, const sw_volume *b, const char *tfname)
{
  sw_tf *tf = NULL;
  sw_diag d;
  if (sw_tf_from_spec(&tf, tfname, a->vmin, a->vmax, &d) != 0)
    fail_msg("%s", d.msg);
  for (int n = 0; n < 3; n++)
    if (a->spacing[n] != b->spacing[n] || memcmp(a->dir[n], b->dir[n], sizeof a->dir[n]) != 0)
      fail_msg("axis %d: spacing %a vs %a, dir %a %a %a vs %a %a %a", n, a->spacing[n],
               b->spacing[n], a->dir[n][0], a->dir[n][1], a->dir[n][2], b->dir[n][0],
               b->dir[n][1], b->dir[n][2]);
  sw_image *ia = render(a, tf, 30, 20, 64, 0), *ib = render(b, tf, 30, 20, 64, 0);
  assert_same_image(ia, ib);
  sw_image_free(ia);
  sw_image_free(ib);
  sw_tf_free(tf);
}

/* ---- DICOM ------------------------------------------------------------------ */

static void
test_dicom_roundtrip(void **state)
{
  (void)state;
  sw_volume *v = headsq_oriented();
  sw_volume *n = as_nrrd(v);
  static const struct { sw_dicom_syntax ts; double slope, intercept; } cases[] = {
    { SW_DICOM_RAW, 1, 0 }, { SW_DICOM_RAW, 1, -1024 }, { SW_DICOM_RLE, 1, 0 },
    { SW_DICOM_JPEG_LOSSLESS, 2, -1000 },
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    /* Odd values do not survive slope 2; give that case even ones. */
    sw_volume *src = v;
    if (cases[i].slope == 2) {
      int16_t *p = v->data;
      for (size_t k = 0; k < v->nvoxels; k++)
        p[k] = (int16_t)(p[k] & ~1);
      sw_volume_free(n);
      n = as_nrrd(v);
    }
    const char *dir = tmp_dir();
    sw_dicom_write_opts o = { cases[i].ts, cases[i].slope, cases[i].intercept, 0 };
    sw_diag d;
    if (sw_dicom_write_series(src, dir, &o, &d) != 0)
      fail_msg("%s", d.msg);
    sw_volume *r = load_ok(dir);
    assert_same_volume(n, r);
    assert_same_render(n, r, "ct-skin");
    sw_volume_free(r);
    rm_dir(dir);
  }
  sw_volume_free(n);
  sw_volume_free(v);
}

/* A file list in any order is the same series as the folder. */
static void
test_dicom_file_list(void **state)
{
  (void)state;
  sw_volume *v = headsq_oriented();
  const char *dir = tmp_dir();
  sw_diag d;
  if (sw_dicom_write_series(v, dir, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  char *list = malloc(v->dims[2] * 4200);
  assert_non_null(list);
  list[0] = '\0';
  for (size_t k = 0; k < v->dims[2]; k++) {
    char p[4200];
    /* Interleaved: even slices first, then odd. */
    size_t s = k < (v->dims[2] + 1) / 2 ? 2 * k : 2 * (k - (v->dims[2] + 1) / 2) + 1;
    snprintf(p, sizeof p, "%s%s/slice_%04zu.dcm", k ? "," : "", dir, s);
    strcat(list, p);
  }
  sw_volume *r = load_ok(list);
  sw_volume *n = as_nrrd(v);
  assert_same_volume(n, r);
  sw_volume_free(r);
  free(list);
  sw_volume_free(n);
  sw_volume_free(v);
  rm_dir(dir);
}

/* Offset of the first (7fe0,0010) tag in the file, or -1. */
static long
pixel_tag_offset(const char *path, long *size)
{
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  fseek(f, 0, SEEK_END);
  *size = ftell(f);
  rewind(f);
  unsigned char *b = malloc((size_t)*size);
  assert_non_null(b);
  assert_int_equal(fread(b, 1, (size_t)*size, f), (size_t)*size);
  fclose(f);
  long at = -1;
  for (long i = 0; i + 4 <= *size && at < 0; i++)
    if (b[i] == 0xe0 && b[i + 1] == 0x7f && b[i + 2] == 0x10 && b[i + 3] == 0x00)
      at = i;
  free(b);
  return at;
}

static void
test_dicom_hostile(void **state)
{
  (void)state;
  sw_volume *v = headsq_oriented();
  sw_diag d;
  char p[4096], q[4096];

  /* A missing slice: uneven spacing, naming the two files around the gap. */
  const char *dir = tmp_dir();
  if (sw_dicom_write_series(v, dir, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  snprintf(p, sizeof p, "%s/slice_%04d.dcm", dir, 40);
  assert_int_equal(remove(p), 0);
  load_fails(dir, "uneven slice spacing");
  load_fails(dir, "slice_0041.dcm");

  /* Two slices at one position. */
  snprintf(q, sizeof q, "%s/slice_%04d.dcm", dir, 41);
  snprintf(p, sizeof p, "%s/slice_%04d.dcm", dir, 40);
  assert_int_equal(link(q, p), 0);
  load_fails(dir, "same position");
  remove(p);
  rm_dir(dir);

  /* Truncated pixel data; then a DICOM file with no pixel data at all;
   * then a file that is not DICOM; each error names the file. */
  dir = tmp_dir();
  if (sw_dicom_write_series(v, dir, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  snprintf(p, sizeof p, "%s/slice_%04d.dcm", dir, 7);
  long size = 0, at = pixel_tag_offset(p, &size);
  assert_true(at > 0);
  assert_int_equal(truncate(p, size - 1000), 0);
  load_fails(dir, "slice_0007.dcm");
  assert_int_equal(truncate(p, at), 0);
  load_fails(dir, "slice_0007.dcm: a DICOM file without pixel data");
  sw_test_write_file(p, "not a DICOM file\n", 17);
  load_fails(dir, "slice_0007.dcm: not a DICOM file");
  rm_dir(dir);

  /* Mixed sizes: one slice of another series' size. */
  dir = tmp_dir();
  if (sw_dicom_write_series(v, dir, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  sw_volume *small = NULL;
  assert_int_equal(sw_volume_create(&small, 8, 8, 3, SW_TYPE_INT16, &d), 0);
  const char *dir2 = tmp_dir();
  assert_int_equal(sw_dicom_write_series(small, dir2, NULL, &d), 0);
  snprintf(p, sizeof p, "%s/slice_%04d.dcm", dir2, 1);
  snprintf(q, sizeof q, "%s/slice_%04d.dcm", dir, 5);
  assert_int_equal(rename(p, q), 0);
  load_fails(dir, "mixed sizes");
  rm_dir(dir2);
  rm_dir(dir);
  sw_volume_free(small);

  /* A gantry tilt (slices shifted along the rows as k grows). */
  dir = tmp_dir();
  sw_dicom_write_opts o = { SW_DICOM_RAW, 1, 0, 0.05 };
  if (sw_dicom_write_series(v, dir, &o, &d) != 0)
    fail_msg("%s", d.msg);
  load_fails(dir, "gantry tilt");
  rm_dir(dir);

  /* Files libFuzzer found reaching GDCM's assertions: an error naming the
   * file, not an abort (the reader's child dies, this process goes on).
   * They are in the fuzz corpus, read from the repository's root. */
  static const struct { const char *file, *needle; } found[] = {
    { "tests/fuzz/corpus/fuzz_dicom/hostile-meta-assert.dcm", "GDCM aborted" },
    { "tests/fuzz/corpus/fuzz_dicom/hostile-partial-element.dcm", "no whole element" },
    { "tests/fuzz/corpus/fuzz_dicom/hostile-bad-vr.dcm", "valid value representation" },
    { "tests/fuzz/corpus/fuzz_dicom/hostile-huge-length.dcm", "hostile-huge-length.dcm" },
  };
  for (size_t i = 0; i < sizeof found / sizeof found[0]; i++)
    if (access(found[i].file, R_OK) == 0)
      load_fails(found[i].file, found[i].needle);
    else
      print_message("  %s: not here (run from the repository's root)\n", found[i].file);

  /* An empty folder, and one that does not exist. */
  dir = tmp_dir();
  load_fails(dir, "holds no files");
  rm_dir(dir);
  load_fails(dir, "unknown volume file extension");
  sw_volume_free(v);
}

/* ---- NIfTI ------------------------------------------------------------------ */

static void
test_nifti_roundtrip(void **state)
{
  (void)state;
  sw_volume *v = headsq_oriented();
  sw_volume *n = as_nrrd(v);
  static const struct { const char *ext; int version; sw_nifti_form form; } cases[] = {
    { ".nii", 1, SW_NIFTI_SFORM }, { ".nii.gz", 1, SW_NIFTI_QFORM },
    { ".nii", 2, SW_NIFTI_QFORM }, { ".nii.gz", 2, SW_NIFTI_SFORM },
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const char *p = sw_test_tmp_path(cases[i].ext);
    sw_diag d;
    if (sw_nifti_write(v, p, cases[i].version, cases[i].form, &d) != 0)
      fail_msg("%s", d.msg);
    sw_volume *r = load_ok(p);
    assert_same_volume(n, r);
    assert_same_render(n, r, "ct-skin");
    sw_volume_free(r);
    remove(p);
  }
  /* No form: the index frame, |pixdim| as the spacing, like a NRRD with
   * spacings only. */
  sw_volume *plain = load_ok(sw_test_data_path("headsq.nhdr"));
  plain->spacing[0] = plain->spacing[1] = 3.25;   /* float32-exact */
  sw_volume *pn = as_nrrd(plain);
  const char *p = sw_test_tmp_path(".nii");
  sw_diag d;
  assert_int_equal(sw_nifti_write(plain, p, 1, SW_NIFTI_NOFORM, &d), 0);
  sw_volume *r = load_ok(p);
  assert_same_volume(pn, r);
  assert_same_render(pn, r, "ct-skin");
  sw_volume_free(pn);
  sw_volume_free(r);

  /* Truncated voxels, a header that is not NIfTI, a 4-D file. */
  FILE *f = fopen(p, "rb");
  assert_non_null(f);
  fseek(f, 0, SEEK_END);
  long size = ftell(f);
  fclose(f);
  assert_int_equal(truncate(p, size - 4096), 0);
  load_fails(p, "truncated");
  /* 4-D: dim[0] = 4, dim[4] = 2 (NIfTI-1 keeps dim[] at byte 40). */
  f = fopen(p, "r+b");
  assert_non_null(f);
  static const unsigned char four[2] = { 4, 0 }, two[2] = { 2, 0 };
  fseek(f, 40, SEEK_SET);
  fwrite(four, 1, 2, f);
  fseek(f, 48, SEEK_SET);
  fwrite(two, 1, 2, f);
  fclose(f);
  load_fails(p, "time series");
  sw_test_write_file(p, "this is not a NIfTI header at all", 33);
  load_fails(p, "not a NIfTI-1 or NIfTI-2 header");
  /* Dims like those of the header libFuzzer found overflowing nifti2_io's
   * stack (tests/fuzz/corpus/fuzz_nifti/hostile-n2-dims.nii): refused
   * before the library reads it. */
  unsigned char h2[604];
  memset(h2, 0, sizeof h2);
  h2[0] = 0x1c; h2[1] = 0x02;                      /* sizeof_hdr 540 */
  memcpy(h2 + 4, "n+2\0\r\n\032\n", 8);
  h2[12] = 4;                                      /* int16 */
  h2[16] = 3;                                      /* dim[0] */
  h2[24 + 5] = 0xc0;                               /* dim[1] = 0xc0 << 40 */
  h2[32] = 2; h2[40] = 2;
  sw_test_write_file(p, h2, sizeof h2);
  load_fails(p, "dim[1]");
  remove(p);
  sw_volume_free(plain);
  sw_volume_free(n);
  sw_volume_free(v);
}

/* ---- the patient frame -------------------------------------------------------- */

/* A 15^3 volume with a bright block 5 mm toward `lps` from the centre,
 * whose index axes point along dir (unit LPS vectors). */
static sw_volume *
marker_volume(const double dir[3][3], const double lps[3])
{
  sw_volume *v = NULL;
  sw_diag d;
  assert_int_equal(sw_volume_create(&v, 15, 15, 15, SW_TYPE_UINT8, &d), 0);
  double axes[3][3], origin[3] = { 0, 0, 0 };
  for (int n = 0; n < 3; n++)
    for (int c = 0; c < 3; c++)
      axes[n][c] = dir[n][c];
  if (sw_orient_set(v, axes, origin, &d) != 0)
    fail_msg("%s", d.msg);
  size_t idx[3];
  for (int n = 0; n < 3; n++) {
    double t = 7.0 + 5.0 * (dir[n][0] * lps[0] + dir[n][1] * lps[1] + dir[n][2] * lps[2]);
    idx[n] = (size_t)lround(t);
  }
  /* A 3^3 block: a ray between two pixel centres still sees it. */
  for (int dk = -1; dk <= 1; dk++)
    for (int dj = -1; dj <= 1; dj++)
      for (int di = -1; di <= 1; di++)
        ((uint8_t *)v->data)[sw_volume_index(v, idx[0] + di, idx[1] + dj, idx[2] + dk)] = 255;
  assert_int_equal(sw_volume_update_range(v, &d), 0);
  return v;
}

/* The centroid of an image's brightness, in pixels. */
static void
centroid(const sw_image *img, double *x, double *y)
{
  double sx = 0, sy = 0, s = 0;
  for (int py = 0; py < img->height; py++)
    for (int px = 0; px < img->width; px++) {
      double w = img->px[((size_t)py * img->width + px) * img->channels];
      sx += w * (px + 0.5);
      sy += w * (py + 0.5);
      s += w;
    }
  assert_true(s > 0);
  *x = sx / s;
  *y = sy / s;
}

/* The marker volume v, written in `format` and read back. */
static sw_volume *
through_format(const sw_volume *v, int format)
{
  sw_diag d;
  const char *p;
  sw_volume *r;
  switch (format) {
  case 0:
    return as_nrrd(v);
  case 1: {
    p = sw_test_tmp_path(".mha");
    FILE *f = fopen(p, "wb");
    assert_non_null(f);
    fprintf(f, "ObjectType = Image\nNDims = 3\nBinaryData = True\nTransformMatrix =");
    for (int n = 0; n < 3; n++)
      fprintf(f, " %.17g %.17g %.17g", v->dir[n][0], v->dir[n][1], v->dir[n][2]);
    fprintf(f, "\nOffset = %.17g %.17g %.17g\nAnatomicalOrientation = RAI\n"
            "ElementSpacing = %.17g %.17g %.17g\nDimSize = %zu %zu %zu\n"
            "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n", v->origin[0], v->origin[1],
            v->origin[2], v->spacing[0], v->spacing[1], v->spacing[2], v->dims[0], v->dims[1],
            v->dims[2]);
    assert_int_equal(fwrite(v->data, 1, v->nvoxels, f), v->nvoxels);
    fclose(f);
    r = load_ok(p);
    remove(p);
    return r;
  }
  case 2:
  case 3:
    p = sw_test_tmp_path(format == 2 ? ".nii" : ".nii.gz");
    assert_int_equal(sw_nifti_write(v, p, format == 2 ? 1 : 2,
                                    format == 2 ? SW_NIFTI_SFORM : SW_NIFTI_QFORM, &d), 0);
    r = load_ok(p);
    remove(p);
    return r;
  default: {
    const char *dir = tmp_dir();
    if (sw_dicom_write_series(v, dir, NULL, &d) != 0)
      fail_msg("%s", d.msg);
    r = load_ok(dir);
    rm_dir(dir);
    return r;
  }
  }
}

static const char *const FORMATS[] = { "NRRD", "MetaImage", "NIfTI-1 sform", "NIfTI-2 qform",
                                       "DICOM" };

/* Frames: identity, flips, permutations, and an oblique one. */
static void
frames(double out[6][3][3])
{
  static const double F[5][3][3] = {
    { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } },     /* LPS */
    { { -1, 0, 0 }, { 0, -1, 0 }, { 0, 0, 1 } },   /* RAS */
    { { 0, 0, -1 }, { 1, 0, 0 }, { 0, -1, 0 } },   /* permuted and flipped */
    { { 0, 1, 0 }, { 0, 0, -1 }, { -1, 0, 0 } },   /* sagittal-like */
    { { 1, 0, 0 }, { 0, 0, 1 }, { 0, 1, 0 } },     /* a reflection (left-handed) */
  };
  memcpy(out, F, sizeof F);
  /* Oblique: 30 degrees about the patient's long axis. */
  double c = cos(M_PI / 6), s = sin(M_PI / 6);
  double O[3][3] = { { c, s, 0 }, { -s, c, 0 }, { 0, 0, 1 } };
  memcpy(out[5], O, sizeof O);
}

/* A marker at the patient's left lands right of centre in the anterior
 * view; one at the top (superior) lands above it; the left view puts the
 * anterior marker on the image's left.  Every format, both renderers. */
static void
test_markers(void **state)
{
  (void)state;
  double F[6][3][3];
  frames(F);
  static const double left[3] = { 1, 0, 0 }, sup[3] = { 0, 0, 1 }, ant[3] = { 0, -1, 0 };
  sw_tf *tf = NULL;
  sw_diag d;
  assert_int_equal(sw_tf_window(&tf, 100, 200, &d), 0);
  for (int fr = 0; fr < 6; fr++)
    for (int fmt = 0; fmt < 5; fmt++) {
      if (fmt == 4 && fr == 4)
        continue;   /* DICOM's slice axis is the normal: no left-handed frames */
      for (int m = 0; m < 3; m++) {
        const double *where = m == 0 ? left : m == 1 ? sup : ant;
        sw_volume *v0 = marker_volume((const double (*)[3])F[fr], where);
        sw_volume *v = through_format(v0, fmt);
        for (int ref = 0; ref < 2; ref++) {
          double az = m == 2 ? 90 : 0, x, y;
          sw_image *img = render(v, tf, az, 0, 48, ref);
          centroid(img, &x, &y);
          const char *what = m == 0 ? "left" : m == 1 ? "superior" : "anterior (left view)";
          int ok = m == 0 ? (x > 30 && fabs(y - 24) < 3)
                 : m == 1 ? (y < 18 && fabs(x - 24) < 3)
                          : (x < 18 && fabs(y - 24) < 3);
          if (!ok)
            fail_msg("%s, frame %d, %s marker, %s: centroid (%.1f, %.1f)", FORMATS[fmt], fr,
                     what, ref ? "reference" : "shear-warp", x, y);
          sw_image_free(img);
        }
        sw_volume_free(v);
        sw_volume_free(v0);
      }
    }
  sw_tf_free(tf);
}

/* A volume that says nothing keeps SCENE.md's camera bit for bit; a
 * declared LPS with an identity frame is the same camera too. */
static void
test_unoriented_unchanged(void **state)
{
  (void)state;
  sw_volume *v = load_ok("phantom:24");
  assert_false(v->oriented);
  assert_false(sw_orient_rotated(v));
  sw_tf *tf = NULL;
  sw_diag d;
  assert_int_equal(sw_tf_preset(&tf, "ramp", v->vmin, v->vmax, &d), 0);
  sw_image *a = render(v, tf, 30, 20, 40, 0);
  /* Declared "LSA": i left, j superior, k anterior, the index frame's own
   * world axes: the rotation is the identity, the image the same. */
  assert_int_equal(sw_orient_declare(v, "LSA", &d), 0);
  double R[3][3];
  sw_orient_rotation(v, R);
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++)
      assert_true(R[r][c] == (r == c));
  sw_image *b = render(v, tf, 30, 20, 40, 0);
  assert_same_image(a, b);
  sw_image_free(a);
  sw_image_free(b);
  sw_tf_free(tf);
  sw_volume_free(v);
}

/* --up: the up vector goes to the image's top; codes are checked. */
static void
test_up_and_codes(void **state)
{
  (void)state;
  double dir[3][3];
  sw_diag d;
  assert_int_equal(sw_orient_parse_code("RAS", dir, &d), 0);
  assert_true(dir[0][0] == -1 && dir[1][1] == -1 && dir[2][2] == 1);
  assert_int_equal(sw_orient_parse_code("lpi", dir, &d), 0);
  assert_true(dir[2][2] == -1);
  assert_int_equal(sw_orient_parse_code("LLS", dir, &d), SW_EINVAL);
  assert_int_equal(sw_orient_parse_code("LP", dir, &d), SW_EINVAL);
  assert_int_equal(sw_orient_parse_code("LPX", dir, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, "L/R"));

  /* A marker at +x of an unoriented volume; --up 1,0,0 shows it on top. */
  static const double I[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
  static const double px[3] = { 1, 0, 0 };
  sw_volume *v = marker_volume(I, px);
  v->oriented = 0;
  double up[3] = { 1, 0, 0 };
  assert_int_equal(sw_orient_set_up(v, up, &d), 0);
  sw_tf *tf = NULL;
  assert_int_equal(sw_tf_window(&tf, 100, 200, &d), 0);
  for (int ref = 0; ref < 2; ref++) {
    sw_image *img = render(v, tf, 0, 0, 48, ref);
    double x, y;
    centroid(img, &x, &y);
    if (!(y < 18 && fabs(x - 24) < 3))
      fail_msg("--up 1,0,0: marker at (%.1f, %.1f)", x, y);
    sw_image_free(img);
  }
  double zero[3] = { 0, 0, 0 };
  assert_int_equal(sw_orient_set_up(v, zero, &d), SW_EINVAL);
  sw_tf_free(tf);
  sw_volume_free(v);

  /* Sheared axes are refused, naming the angle. */
  sw_volume *w = NULL;
  assert_int_equal(sw_volume_create(&w, 2, 2, 2, SW_TYPE_UINT8, &d), 0);
  double sheared[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0.1, 1 } }, o[3] = { 0, 0, 0 };
  assert_int_equal(sw_orient_set(w, sheared, o, &d), SW_EUNSUPPORTED);
  assert_non_null(strstr(d.msg, "not orthogonal"));
  sw_volume_free(w);
}

/* A 2x2x2 uint8 NRRD with these extra header lines. */
static void
write_tiny_nrrd(const char *p, const char *fields)
{
  static const unsigned char data[8] = { 0 };
  char buf[1024];
  snprintf(buf, sizeof buf, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
           "encoding: raw\n%s\n", fields);
  size_t n = strlen(buf);
  memcpy(buf + n, data, 8);
  sw_test_write_file(p, buf, n + 8);
}

/* An oblique NRRD in a patient space loads; in no space it is refused;
 * RAS directions are converted. */
static void
test_nrrd_spaces(void **state)
{
  (void)state;
  const char *p = sw_test_tmp_path(".nrrd");
  write_tiny_nrrd(p, "space: RAS\nspace directions: (2,0,0) (0,-3,0) (0,0,4)\n"
                     "space origin: (1,2,3)\n");
  sw_volume *v = load_ok(p);
  assert_true(v->oriented);
  assert_true(v->dir[0][0] == -1 && v->dir[1][1] == 1 && v->dir[2][2] == 1);
  assert_true(v->origin[0] == -1 && v->origin[1] == -2 && v->origin[2] == 3);
  assert_true(v->spacing[0] == 2 && v->spacing[1] == 3 && v->spacing[2] == 4);
  sw_volume_free(v);

  write_tiny_nrrd(p, "space: LPS\nspace directions: (0.8660254037844386,0.5,0) "
                     "(-0.5,0.8660254037844386,0) (0,0,1)\n");
  v = load_ok(p);
  assert_true(v->oriented && fabs(v->dir[0][1] - 0.5) < 1e-12);
  sw_volume_free(v);

  write_tiny_nrrd(p, "space: LPS\nspace directions: (1,0,0) (0.2,1,0) (0,0,1)\n");
  load_fails(p, "not orthogonal");

  /* scanner-xyz is not a patient space: the index frame. */
  write_tiny_nrrd(p, "space: scanner-xyz\nspace directions: (-1,0,0) (0,1,0) (0,0,1)\n");
  v = load_ok(p);
  assert_false(v->oriented);
  sw_volume_free(v);
  remove(p);
}

/* ---- the crop box ------------------------------------------------------------ */

/* The whole box cut out is the volume itself, bit for bit, in both
 * renderers; a smaller box keeps what is inside it where it was (the view
 * stays the whole volume's) and removes what is outside, in the patient
 * frame too. */
static void
test_crop(void **state)
{
  (void)state;
  sw_diag d;
  sw_tf *tf = NULL;
  assert_int_equal(sw_tf_window(&tf, 100, 200, &d), 0);
  sw_volume *v = load_ok("phantom:32");
  size_t lo[3] = { 0, 0, 0 }, hi[3] = { 31, 31, 31 };
  sw_volume *c = NULL;
  assert_int_equal(sw_volume_crop(&c, v, lo, hi, &d), 0);
  for (int ref = 0; ref < 2; ref++) {
    sw_image *a = render(v, tf, 30, 20, 40, ref), *b = render(c, tf, 30, 20, 40, ref);
    assert_same_image(a, b);
    sw_image_free(a);
    sw_image_free(b);
  }
  sw_volume_free(c);
  hi[0] = 32;
  assert_int_equal(sw_volume_crop(&c, v, lo, hi, &d), SW_ERANGE);
  sw_volume_free(v);

  /* Markers left and superior; a box holding the left one only. */
  double F[6][3][3];
  frames(F);
  static const double left[3] = { 1, 0, 0 }, sup[3] = { 0, 0, 1 };
  for (int fr = 0; fr < 6; fr += 2) {
    sw_volume *ml = marker_volume((const double (*)[3])F[fr], left);
    sw_volume *ms = marker_volume((const double (*)[3])F[fr], sup);
    size_t blo[3], bhi[3];
    for (int n = 0; n < 3; n++) {
      /* Around the left marker: 2 voxels either side of its centre. */
      double t = 7.0 + 5.0 * F[fr][n][0];
      blo[n] = (size_t)lround(t) - 2;
      bhi[n] = (size_t)lround(t) + 2;
    }
    sw_volume *cl = NULL, *cs = NULL;
    assert_int_equal(sw_volume_crop(&cl, ml, blo, bhi, &d), 0);
    assert_int_equal(sw_volume_crop(&cs, ms, blo, bhi, &d), 0);
    for (int ref = 0; ref < 2; ref++) {
      double x0, y0, x1, y1;
      sw_image *a = render(ml, tf, 0, 0, 48, ref), *b = render(cl, tf, 0, 0, 48, ref);
      centroid(a, &x0, &y0);
      centroid(b, &x1, &y1);
      if (fabs(x0 - x1) > 0.25 || fabs(y0 - y1) > 0.25)
        fail_msg("frame %d, %s: marker at (%.2f, %.2f), cropped (%.2f, %.2f)", fr,
                 ref ? "reference" : "shear-warp", x0, y0, x1, y1);
      sw_image_free(a);
      sw_image_free(b);
      sw_image *e = render(cs, tf, 0, 0, 48, ref);
      for (int i = 0; i < 48 * 48; i++)
        if (e->px[i] != 0.0f)
          fail_msg("frame %d: the superior marker outside the box shows", fr);
      sw_image_free(e);
    }
    sw_volume_free(cl);
    sw_volume_free(cs);
    sw_volume_free(ml);
    sw_volume_free(ms);
  }
  sw_tf_free(tf);
}

/* ---- window and level ----------------------------------------------------------- */

static void
test_window_level(void **state)
{
  (void)state;
  sw_tf *tf = NULL;
  sw_diag d;
  assert_int_equal(sw_tf_window(&tf, 400, 40, &d), 0);
  double a, g;
  sw_tf_eval(tf, -160, &a, &g);
  assert_true(a == 0 && g == 0);
  sw_tf_eval(tf, 40, &a, &g);
  assert_true(fabs(a - 0.5) < 1e-12 && fabs(g - 0.5) < 1e-12);
  sw_tf_eval(tf, 240, &a, &g);
  assert_true(a == 1 && g == 1);
  sw_tf_eval(tf, 5000, &a, &g);
  assert_true(a == 1 && g == 1);
  sw_tf_eval(tf, -5000, &a, &g);
  assert_true(a == 0 && g == 0);
  sw_tf_free(tf);
  assert_int_equal(sw_tf_window(&tf, 0, 40, &d), SW_EINVAL);
  assert_int_equal(sw_tf_window(&tf, -1, 40, &d), SW_EINVAL);
  assert_int_equal(sw_tf_window(&tf, NAN, 40, &d), SW_EINVAL);
  assert_int_equal(sw_tf_window(&tf, 1e-300, 1e300, &d), SW_ERANGE);
  assert_null(tf);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_dicom_roundtrip),
    cmocka_unit_test(test_dicom_file_list),
    cmocka_unit_test(test_dicom_hostile),
    cmocka_unit_test(test_nifti_roundtrip),
    cmocka_unit_test(test_markers),
    cmocka_unit_test(test_unoriented_unchanged),
    cmocka_unit_test(test_up_and_codes),
    cmocka_unit_test(test_nrrd_spaces),
    cmocka_unit_test(test_window_level),
    cmocka_unit_test(test_crop),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
