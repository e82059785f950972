/* volpack.c: Lacroute's VolPack (Debian's libvolpack1-dev) rendering
 * SCENE.md's scene, for `bench --with-volpack`.  Built only by
 * `make bench-volpack`.
 *
 * How the scene is mapped onto VolPack
 * ------------------------------------
 *
 * Voxels.  VolPack's raw-voxel path with our own voxel array: a 16-bit
 * scalar field, and in front of it when shading a 16-bit encoded normal
 * (vpNormalIndex) and an 8-bit colour index (see Colour).  The scalar is the sample's offset from the volume's
 * minimum, q = v - vmin, for integer volumes whose range fits in 16 bits (so
 * the transfer function is looked up exactly at every sample value, as
 * VolPack's 8-bit vpVolumeNormals/vpClassifyScalars path could not do for
 * 12- and 16-bit CT), and otherwise (float32, wider ranges) the range
 * [vmin, vmax] quantized to 65536 levels.  The normal is SCENE.md's: central
 * differences divided by the spacing, one-sided on the border, zero along an
 * axis with a single sample, normalized in world space.  vpClassifyVolume
 * then classifies and run-length encodes the volume for all three principal
 * axes: that call is the preprocessing timed (sw_vp_preprocess_ms), as the
 * classification and encoding VolPack itself does; building our voxel array
 * (quantizing, and the normals, the part vpVolumeNormals would do) is not
 * counted.  The raw voxels are freed afterwards.
 *
 * Opacity.  The classifier table holds, per scalar level, the opacity of a
 * slab one voxel step thick: 1 - (1 - alpha)^s, with alpha from sw_tf_eval
 * (per world unit) and s = (sx sy sz)^(1/3).  VolPack then corrects it per
 * view by the path length through one slice *in voxel units*,
 * sqrt(1 + shear_i^2 + shear_j^2), so with unit (or any isotropic) spacing
 * the result is SCENE.md's alpha_delta exactly.  With anisotropic spacing
 * VolPack has no notion of the spacing in its correction: it gives a slice
 * the optical depth of s sqrt(1 + shear_i^2 + shear_j^2) world units where
 * SCENE.md has the world length of the ray through the slice (for cthead's
 * 1 x 1 x 2 voxels, 2^(-2/3) of SCENE.md's optical depth viewed along z and
 * 2^(1/3) of it viewed along x or y).  The geometry is still right: the
 * spacing is a scale in the view matrix.
 *
 * Colour.  A lookup shader.  Without shading, one material whose colour
 * table is indexed by the scalar field and holds 255 * colour(v) (1 channel
 * for a gray transfer function, 3 for rgb).  With shading, the colour table
 * is indexed by the normal and filled by vpShadeTable each frame, with one
 * directional light of colour 1 along -c (the headlight), two-sided
 * lighting (VP_LIGHT_BOTH_SIDES, so |n.c|) and materials with ambient 0.3,
 * diffuse 0.7 and no specular: one material per colour channel (red, green,
 * blue for rgb; for gray a second, black material, because VolPack ignores
 * the weight table when there is a single material), each weighted by that
 * channel of colour(v).  VolPack indexes the weights by an 8-bit field, so
 * the voxel carries a third field, the index of its colour in a palette of
 * 256 colours spaced along the transfer function's colour curve (error at
 * most 1/510 of the curve's length).  So a voxel's colour is
 * colour(v) (0.3 + 0.7 |n.c|), as in SCENE.md.  The rows
 * of the zero normal (indices 0 and 1, which VolPack reserves for it) are
 * overwritten with factor 1, as SCENE.md asks where |g| = 0.  The normals
 * are in world space and the model matrix is the identity, so VolPack's
 * object-space light is c itself and n.c is the world dot product.
 *
 * Camera.  VolPack's object coordinates are voxel indices; it maps index i
 * to (i - n/2)/N with N the largest dimension (its "prematrix"), where
 * SCENE.md puts it at (i - (n-1)/2) s.  The model matrix is the identity
 * and the view matrix is
 *     V = R * diag(sx, sy, sz) * [ N I | (1/2, 1/2, 1/2) ]
 * whose right factor undoes the prematrix up to SCENE.md's centring
 * (N (i - n/2)/N + 1/2 = i - (n-1)/2), the middle one applies the spacing
 * and R has rows r, u, c of SCENE.md's camera, so eye coordinates are
 * (P.r, P.u, P.c) in world units.  The projection is orthographic
 * (vpWindow, VP_PARALLEL) over extent_w x extent_h = D/zoom x D/zoom * H/W,
 * shifted by half a pixel: VolPack samples image pixel x at window
 * coordinate x where SCENE.md samples the pixel's centre x + 1/2, so the
 * window is [-w/2 + w/(2W), w/2 + w/(2W)] (and likewise in height).  With
 * near < far VolPack's viewer looks along eye +z, contrary to its manual,
 * while SCENE.md's eye looks along -c, so the projection is a z mirror
 * applied after the window (P = diag(1, 1, -1, 1) * Window).  VolPack's
 * image row 0 is the bottom row: rows are flipped when the 8-bit image is
 * converted to an sw_image (value / 255, row 0 at the top).
 *
 * Where VolPack differs from SCENE.md (measured, not corrected):
 *  - classification before interpolation: voxels are classified and shaded
 *    at the grid points and their opacity-weighted colours interpolated
 *    bilinearly within each slice, where SCENE.md interpolates the scalar
 *    and classifies after; one sample per slice along the ray;
 *  - voxel opacities are quantized to 8 bits (VP_OPACITY_MAX = 255) in the
 *    per-view opacity correction, and the final image is truncated (not
 *    rounded) to 8 bits per channel, a bias of -1/2 level on average;
 *  - normals are quantized to VolPack's 13-bit code and shading is per
 *    voxel, not per sample;
 *  - opacity correction ignores anisotropic spacing (above);
 *  - an axis with a single sample is not a slab one spacing thick (such
 *    volumes are refused).
 *
 * Settings: VP_MAX_RAY_OPACITY = SW_DEFAULT_STOP_ALPHA (0.995, our own
 * renderer's early-termination threshold, so both stop rays alike; VolPack's
 * default 1.0 never stops and its suggested 0.95 costs accuracy);
 * VP_MIN_VOXEL_OPACITY = 0, VolPack's default: only voxels whose opacity is
 * exactly zero are dropped from the encoding.  VolPack is single-threaded.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#pragma GCC diagnostic ignored "-Wpedantic"
#include <volpack.h>
#pragma GCC diagnostic pop

#include "sw_renderer.h"
#include "sw_volpack.h"
#include "sw_now.h"

#define SW__VP_LEVELS_MAX 65535u   /* largest 16-bit scalar level */

/* The raw voxel with shading.  VolPack wants the shading fields first and
 * copies them into its classified volume; the scalar is only classified.
 * Without shading a voxel is the 16-bit scalar alone, which is then both the
 * classified and the colour-table field. */
typedef struct sw__vp_voxel {
  uint16_t normal;   /* vpNormalIndex code; 0 for a zero gradient */
  uint8_t color;     /* palette entry of the scalar's colour */
  uint8_t pad;
  uint16_t scalar;   /* scalar level */
} sw__vp_voxel;

struct sw_vp {
  vpContext *vpc;
  int shade;
  int channels;
  int materials;          /* lookup-shader materials */
  unsigned levels;        /* scalar levels - 1 (the field's maximum) */
  size_t dims[3];
  double spacing[3];
  double preprocess_ms, preprocess_cpu_ms;
  float *opacity_table;   /* levels + 1 */
  float *color_table;     /* shade: (VP_NORM_MAX+1) * materials * channels;
                             else: (levels+1) * channels */
  float *weight_table;    /* shade only: 256 * materials (the palette) */
  uint8_t *palette_index; /* shade only: levels + 1, each level's entry */
  unsigned char *pixels;  /* VolPack's 8-bit image */
  int width, height;
};

/* VolPack keeps its own sticky error; every call here checks its return
 * value at once and turns it into an SW_E* code with VolPack's text. */
static int
sw__vp_check(sw_diag *diag, vpResult rc, const char *what)
{
  if (rc == VP_OK)
    return 0;
  int err = SW_EINVAL;
  if (rc == VPERROR_LIMIT_EXCEEDED || rc == VPERROR_BAD_SIZE)
    err = SW_ETOOBIG;
  else if (rc == VPERROR_IO)
    err = SW_EIO;
  return sw_diag_set(diag, err, "volpack: %s: %s", what,
                     vpGetErrorString((int)rc));
}

/* Scalar level of a sample and the value a level stands for. */
static unsigned
sw__vp_level(const sw_vp *vp, double v, double vmin, double vmax)
{
  if (vmax <= vmin)
    return 0;
  double t = (v - vmin) / (vmax - vmin) * vp->levels;
  if (!(t > 0))
    return 0;
  if (t >= vp->levels)
    return vp->levels;
  return (unsigned)lround(t);
}

static double
sw__vp_level_value(const sw_vp *vp, unsigned q, double vmin, double vmax)
{
  if (vmax <= vmin)
    return vmin;
  return vmin + (vmax - vmin) * q / vp->levels;
}

/* World-space unit gradient direction at a grid point, per SCENE.md, or
 * all zeros where the gradient vanishes. */
static void
sw__vp_normal(const sw_volume *vol, size_t i, size_t j, size_t k, double n[3])
{
  const size_t idx[3] = {i, j, k};
  double g[3];
  for (int a = 0; a < 3; a++) {
    size_t na = vol->dims[a];
    if (na < 2) {
      g[a] = 0;
      continue;
    }
    size_t lo[3] = {i, j, k}, hi[3] = {i, j, k};
    double h = 2;
    if (idx[a] == 0) {
      hi[a] = 1;
      h = 1;
    } else if (idx[a] == na - 1) {
      lo[a] = na - 2;
      h = 1;
    } else {
      lo[a] = idx[a] - 1;
      hi[a] = idx[a] + 1;
    }
    double vhi = sw_volume_get(vol, sw_volume_index(vol, hi[0], hi[1], hi[2]));
    double vlo = sw_volume_get(vol, sw_volume_index(vol, lo[0], lo[1], lo[2]));
    g[a] = (vhi - vlo) / (h * vol->spacing[a]);
  }
  double len = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  for (int a = 0; a < 3; a++)
    n[a] = len > 0 ? g[a] / len : 0;
}

/* VolPack indexes the material weights by an 8-bit field, so with shading
 * the transfer function's colours become a palette of 256 entries: the
 * levels are spaced along the colour curve by arc length (over the levels
 * that are not fully transparent) and each entry is the mean colour of its
 * levels, so the palette error is at most half the curve's length / 255. */
static void
sw__vp_palette(sw_vp *vp, const double *colors, size_t nlev)
{
  const float *op = vp->opacity_table;
  double total = 0;
  for (size_t q = 1; q < nlev; q++)
    if (op[q] > 0 || op[q - 1] > 0) {
      double d2 = 0;
      for (int c = 0; c < vp->channels; c++) {
        double dc = colors[q * 3 + c] - colors[(q - 1) * 3 + c];
        d2 += dc * dc;
      }
      total += sqrt(d2);
    }
  double sum[256][3] = {{0}};
  double count[256] = {0};
  double len = 0;
  for (size_t q = 0; q < nlev; q++) {
    if (q > 0 && (op[q] > 0 || op[q - 1] > 0)) {
      double d2 = 0;
      for (int c = 0; c < vp->channels; c++) {
        double dc = colors[q * 3 + c] - colors[(q - 1) * 3 + c];
        d2 += dc * dc;
      }
      len += sqrt(d2);
    }
    int w = total > 0 ? (int)lround(255 * len / total) : 0;
    if (w > 255)
      w = 255;
    vp->palette_index[q] = (uint8_t)w;
    /* Transparent levels count for little: they are never seen. */
    double weight = op[q] > 0 ? 1 : 1e-9;
    for (int c = 0; c < vp->channels; c++)
      sum[w][c] += weight * colors[q * 3 + c];
    count[w] += weight;
  }
  for (int w = 0; w < 256; w++)
    for (int c = 0; c < vp->channels; c++)
      vp->weight_table[w * vp->materials + c] =
          count[w] > 0 ? (float)(sum[w][c] / count[w]) : 0.0f;
}

static int
sw__vp_tables(sw_vp *vp, const sw_volume *vol, const sw_tf *tf, sw_diag *diag)
{
  size_t nlev = (size_t)vp->levels + 1;
  size_t ncolor = vp->shade ? (size_t)(VP_NORM_MAX + 1) * vp->materials *
                                  vp->channels
                            : nlev * vp->channels;
  vp->opacity_table = calloc(nlev, sizeof(float));
  vp->color_table = calloc(ncolor, sizeof(float));
  double *colors = vp->shade ? calloc(nlev * 3, sizeof(double)) : NULL;
  if (vp->shade) {
    vp->weight_table = calloc(256 * (size_t)vp->materials, sizeof(float));
    vp->palette_index = calloc(nlev, 1);
  }
  if (!vp->opacity_table || !vp->color_table ||
      (vp->shade && (!vp->weight_table || !vp->palette_index || !colors))) {
    free(colors);
    return sw_diag_set(diag, SW_ENOMEM, "volpack: out of memory for tables");
  }

  /* One voxel step stands for s world units (see the top of the file). */
  double s = cbrt(vol->spacing[0] * vol->spacing[1] * vol->spacing[2]);
  for (size_t q = 0; q < nlev; q++) {
    double alpha, color[3];
    sw_tf_eval(tf, sw__vp_level_value(vp, (unsigned)q, vol->vmin, vol->vmax),
               &alpha, color);
    vp->opacity_table[q] = (float)(1 - pow(1 - alpha, s));
    for (int c = 0; c < vp->channels; c++) {
      if (vp->shade)
        colors[q * 3 + c] = color[c];
      else
        vp->color_table[q * vp->channels + c] = (float)(255 * color[c]);
    }
  }
  if (vp->shade)
    sw__vp_palette(vp, colors, nlev);
  free(colors);
  return 0;
}

static int
sw__vp_shader(sw_vp *vp, sw_diag *diag)
{
  vpContext *vpc = vp->vpc;
  int rc;
  if (!vp->shade) {
    size_t bytes = ((size_t)vp->levels + 1) * vp->channels * sizeof(float);
    return sw__vp_check(diag, vpSetLookupShader(vpc, vp->channels, 1, 0,
                                                vp->color_table, (int)bytes,
                                                0, NULL, 0),
                        "vpSetLookupShader");
  }
  size_t cbytes = (size_t)(VP_NORM_MAX + 1) * vp->materials * vp->channels *
                  sizeof(float);
  size_t wbytes = 256 * (size_t)vp->materials * sizeof(float);
  if ((rc = sw__vp_check(diag,
                         vpSetLookupShader(vpc, vp->channels, vp->materials, 0,
                                           vp->color_table, (int)cbytes, 1,
                                           vp->weight_table, (int)wbytes),
                         "vpSetLookupShader")) != 0)
    return rc;
  for (int m = 0; m < vp->materials; m++) {
    /* Material m reflects channel m only (gray: material 1 is black). */
    double e[3] = {0, 0, 0};
    if (vp->channels == 3)
      e[m] = 1;
    else
      e[0] = e[1] = e[2] = (m == 0);
    int mat = VP_MATERIAL0 + m;
    if ((rc = sw__vp_check(diag,
                           vpSetMaterial(vpc, mat, VP_AMBIENT, VP_BOTH_SIDES,
                                         0.3 * e[0], 0.3 * e[1], 0.3 * e[2]),
                           "vpSetMaterial")) != 0 ||
        (rc = sw__vp_check(diag,
                           vpSetMaterial(vpc, mat, VP_DIFFUSE, VP_BOTH_SIDES,
                                         0.7 * e[0], 0.7 * e[1], 0.7 * e[2]),
                           "vpSetMaterial")) != 0 ||
        (rc = sw__vp_check(diag,
                           vpSetMaterial(vpc, mat, VP_SPECULAR, VP_BOTH_SIDES,
                                         0, 0, 0),
                           "vpSetMaterial")) != 0)
      return rc;
  }
  if ((rc = sw__vp_check(diag, vpSetLight(vpc, VP_LIGHT0, VP_COLOR, 1, 1, 1),
                         "vpSetLight")) != 0 ||
      (rc = sw__vp_check(diag, vpEnable(vpc, VP_LIGHT0, 1), "vpEnable")) != 0 ||
      (rc = sw__vp_check(diag, vpEnable(vpc, VP_LIGHT_BOTH_SIDES, 1),
                         "vpEnable")) != 0)
    return rc;
  return 0;
}

int
sw_vp_create(sw_vp **out, const sw_volume *vol, const sw_tf *tf, int shade,
             sw_diag *diag)
{
  *out = NULL;
  if (!vol || !tf || (tf->channels != 1 && tf->channels != 3))
    return sw_diag_set(diag, SW_EINVAL, "volpack: invalid volume or tf");
  for (int a = 0; a < 3; a++)
    if (vol->dims[a] < 2 || vol->dims[a] > VP_MAX_VOLUME_DIM)
      return sw_diag_set(diag, SW_EUNSUPPORTED,
                         "volpack: each dimension must be 2..%d (got %zu)",
                         VP_MAX_VOLUME_DIM, vol->dims[a]);
  size_t voxel_bytes = shade ? sizeof(sw__vp_voxel) : sizeof(uint16_t);
  if (vol->nvoxels > (size_t)INT32_MAX / voxel_bytes)
    return sw_diag_set(diag, SW_ETOOBIG,
                       "volpack: %zu voxels exceed its int-sized arrays",
                       vol->nvoxels);

  sw_vp *vp = calloc(1, sizeof(*vp));
  if (!vp)
    return sw_diag_set(diag, SW_ENOMEM, "volpack: out of memory");
  vp->shade = shade != 0;
  vp->channels = tf->channels;
  vp->materials = vp->channels == 3 ? 3 : 2;
  memcpy(vp->dims, vol->dims, sizeof(vp->dims));
  memcpy(vp->spacing, vol->spacing, sizeof(vp->spacing));
  double range = vol->vmax - vol->vmin;
  int integral = vol->type != SW_TYPE_FLOAT32;
  if (integral && range <= SW__VP_LEVELS_MAX)
    vp->levels = range >= 1 ? (unsigned)range : 1;
  else
    vp->levels = SW__VP_LEVELS_MAX;

  void *voxels = NULL;
  int rc;
  if ((rc = sw__vp_tables(vp, vol, tf, diag)) != 0)
    goto fail;
  vp->vpc = vpCreateContext();
  if (!vp->vpc) {
    rc = sw_diag_set(diag, SW_ENOMEM, "volpack: vpCreateContext failed");
    goto fail;
  }
  vpContext *vpc = vp->vpc;
  int nx = (int)vol->dims[0], ny = (int)vol->dims[1], nz = (int)vol->dims[2];
  int nfields = vp->shade ? 3 : 1;
  int sfield = vp->shade ? 2 : 0;   /* the scalar's field number */
  if ((rc = sw__vp_check(diag, vpSetVolumeSize(vpc, nx, ny, nz),
                         "vpSetVolumeSize")) != 0 ||
      (rc = sw__vp_check(diag,
                         vpSetVoxelSize(vpc, (int)voxel_bytes, nfields,
                                        vp->shade ? 2 : 1, 1),
                         "vpSetVoxelSize")) != 0)
    goto fail;
  if (vp->shade) {
    if ((rc = sw__vp_check(diag,
                           vpSetVoxelField(vpc, 0, 2,
                                           offsetof(sw__vp_voxel, normal),
                                           VP_NORM_MAX),
                           "vpSetVoxelField")) != 0 ||
        (rc = sw__vp_check(diag,
                           vpSetVoxelField(vpc, 1, 1,
                                           offsetof(sw__vp_voxel, color), 255),
                           "vpSetVoxelField")) != 0 ||
        (rc = sw__vp_check(diag,
                           vpSetVoxelField(vpc, 2, 2,
                                           offsetof(sw__vp_voxel, scalar),
                                           (int)vp->levels),
                           "vpSetVoxelField")) != 0)
      goto fail;
  } else if ((rc = sw__vp_check(diag,
                                vpSetVoxelField(vpc, 0, 2, 0, (int)vp->levels),
                                "vpSetVoxelField")) != 0) {
    goto fail;
  }

  voxels = malloc(vol->nvoxels * voxel_bytes);
  if (!voxels) {
    rc = sw_diag_set(diag, SW_ENOMEM, "volpack: out of memory for voxels");
    goto fail;
  }
  size_t idx = 0;
  for (size_t k = 0; k < vol->dims[2]; k++)
    for (size_t j = 0; j < vol->dims[1]; j++)
      for (size_t i = 0; i < vol->dims[0]; i++, idx++) {
        unsigned q = sw__vp_level(vp, sw_volume_get(vol, idx), vol->vmin,
                                  vol->vmax);
        if (vp->shade) {
          double n[3];
          sw__vp_normal(vol, i, j, k, n);
          sw__vp_voxel *vx = (sw__vp_voxel *)voxels + idx;
          vx->normal = (n[0] == 0 && n[1] == 0 && n[2] == 0)
                           ? 0
                           : (uint16_t)vpNormalIndex(n[0], n[1], n[2]);
          vx->color = vp->palette_index[q];
          vx->pad = 0;
          vx->scalar = (uint16_t)q;
        } else {
          ((uint16_t *)voxels)[idx] = (uint16_t)q;
        }
      }
  int vb = (int)voxel_bytes;
  if ((rc = sw__vp_check(diag,
                         vpSetRawVoxels(vpc, voxels,
                                        (int)(vol->nvoxels * voxel_bytes), vb,
                                        vb * nx, vb * nx * ny),
                         "vpSetRawVoxels")) != 0 ||
      (rc = sw__vp_check(diag,
                         vpSetClassifierTable(vpc, 0, sfield, vp->opacity_table,
                                              (int)(((size_t)vp->levels + 1) *
                                                    sizeof(float))),
                         "vpSetClassifierTable")) != 0 ||
      (rc = sw__vp_check(diag, vpSetd(vpc, VP_MIN_VOXEL_OPACITY, 0.0),
                         "vpSetd")) != 0 ||
      (rc = sw__vp_check(diag,
                         vpSetd(vpc, VP_MAX_RAY_OPACITY, SW_DEFAULT_STOP_ALPHA),
                         "vpSetd")) != 0)
    goto fail;
  double t0 = sw_now_ms(), c0 = sw_cpu_ms();
  if ((rc = sw__vp_check(diag, vpClassifyVolume(vpc), "vpClassifyVolume")) != 0)
    goto fail;
  vp->preprocess_ms = sw_now_ms() - t0;
  vp->preprocess_cpu_ms = sw_cpu_ms() - c0;
  /* The classified volume holds copies of every field VolPack needs; the
   * raw voxels are not read again (only vpRenderRawVolume would). */
  free(voxels);
  voxels = NULL;
  if ((rc = sw__vp_shader(vp, diag)) != 0)
    goto fail;
  *out = vp;
  return 0;

fail:
  free(voxels);
  sw_vp_free(vp);
  return rc;
}

double
sw_vp_preprocess_ms(const sw_vp *vp)
{
  return vp ? vp->preprocess_ms : 0;
}

double
sw_vp_preprocess_cpu_ms(const sw_vp *vp)
{
  return vp ? vp->preprocess_cpu_ms : 0;
}

size_t
sw_vp_encoding_bytes(const sw_vp *vp)
{
  if (!vp || !vp->vpc)
    return 0;
  static const int opts[3] = {VP_VIEW_X_SIZE, VP_VIEW_Y_SIZE, VP_VIEW_Z_SIZE};
  size_t total = 0;
  for (int a = 0; a < 3; a++) {
    int v = 0;
    if (vpGeti(vp->vpc, opts[a], &v) == VP_OK && v > 0)
      total += (size_t)v;
  }
  return total;
}

/* Loads SCENE.md's camera into VolPack's view and projection matrices. */
static int
sw__vp_set_view(sw_vp *vp, const sw_camera *cam, sw_diag *diag)
{
  vpContext *vpc = vp->vpc;
  double nmax = (double)vp->dims[0];
  for (int a = 1; a < 3; a++)
    if ((double)vp->dims[a] > nmax)
      nmax = (double)vp->dims[a];
  const double *rows[3] = {cam->r, cam->u, cam->c};
  vpMatrix4 view;
  memset(view, 0, sizeof(view));
  for (int row = 0; row < 3; row++) {
    for (int a = 0; a < 3; a++) {
      double w = rows[row][a] * vp->spacing[a];
      view[row][a] = w * nmax;
      view[row][3] += w * 0.5;
    }
  }
  view[3][3] = 1;

  vpMatrix4 ident, mirror;
  memset(ident, 0, sizeof(ident));
  for (int a = 0; a < 4; a++)
    ident[a][a] = 1;
  memcpy(mirror, ident, sizeof(mirror));
  mirror[2][2] = -1;

  double w = cam->extent_w, h = cam->extent_h;
  double left = -w / 2 + w / (2.0 * cam->view.width);
  double bottom = -h / 2 + h / (2.0 * cam->view.height);
  double depth = cam->diag;   /* the whole box lies within +-D/2 */
  int rc;
  if ((rc = sw__vp_check(diag, vpSeti(vpc, VP_CONCAT_MODE, VP_CONCAT_RIGHT),
                         "vpSeti")) != 0 ||
      (rc = sw__vp_check(diag, vpCurrentMatrix(vpc, VP_MODEL),
                         "vpCurrentMatrix")) != 0 ||
      (rc = sw__vp_check(diag, vpSetMatrix(vpc, ident), "vpSetMatrix")) != 0 ||
      (rc = sw__vp_check(diag, vpCurrentMatrix(vpc, VP_VIEW),
                         "vpCurrentMatrix")) != 0 ||
      (rc = sw__vp_check(diag, vpSetMatrix(vpc, view), "vpSetMatrix")) != 0 ||
      (rc = sw__vp_check(diag, vpCurrentMatrix(vpc, VP_PROJECT),
                         "vpCurrentMatrix")) != 0 ||
      (rc = sw__vp_check(diag, vpSetMatrix(vpc, mirror), "vpSetMatrix")) != 0 ||
      (rc = sw__vp_check(diag,
                         vpWindow(vpc, VP_PARALLEL, left, left + w, bottom,
                                  bottom + h, -depth, depth),
                         "vpWindow")) != 0 ||
      (rc = sw__vp_check(diag, vpCurrentMatrix(vpc, VP_MODEL),
                         "vpCurrentMatrix")) != 0)
    return rc;
  if (vp->shade) {
    /* Headlight; the model matrix is the identity, so this is world space. */
    if ((rc = sw__vp_check(diag,
                           vpSetLight(vpc, VP_LIGHT0, VP_DIRECTION, -cam->c[0],
                                      -cam->c[1], -cam->c[2]),
                           "vpSetLight")) != 0 ||
        (rc = sw__vp_check(diag, vpShadeTable(vpc), "vpShadeTable")) != 0)
      return rc;
    /* Rows 0 and 1 are the zero normal: SCENE.md's factor 1 there. */
    for (int row = 0; row < 2; row++)
      for (int m = 0; m < vp->materials; m++)
        for (int c = 0; c < vp->channels; c++) {
          int lit = vp->channels == 3 ? (m == c) : (m == 0);
          vp->color_table[((size_t)row * vp->materials + m) * vp->channels +
                          c] = lit ? 255.0f : 0.0f;
        }
  }
  return 0;
}

int
sw_vp_render(sw_vp *vp, const sw_view *view, sw_image **out, sw_diag *diag)
{
  *out = NULL;
  if (!vp || !view)
    return sw_diag_set(diag, SW_EINVAL, "volpack: no context or view");
  sw_camera cam;
  int rc = sw_camera_setup(&cam, view, vp->dims, vp->spacing, diag);
  if (rc != 0)
    return rc;
  int ch = vp->channels;
  if (view->width != vp->width || view->height != vp->height) {
    size_t n;
    if ((rc = sw_size_mul(&n, (size_t)view->width, (size_t)view->height)) ||
        (rc = sw_size_mul(&n, n, (size_t)ch)) || n > INT32_MAX)
      return sw_diag_set(diag, SW_ETOOBIG, "volpack: image too large");
    unsigned char *px = realloc(vp->pixels, n);
    if (!px)
      return sw_diag_set(diag, SW_ENOMEM, "volpack: out of memory for image");
    vp->pixels = px;
    vp->width = vp->height = 0;   /* until VolPack has taken the buffer */
    if ((rc = sw__vp_check(diag,
                           vpSetImage(vp->vpc, vp->pixels, view->width,
                                      view->height, view->width * ch,
                                      ch == 3 ? VP_RGB : VP_LUMINANCE),
                           "vpSetImage")) != 0)
      return rc;
    vp->width = view->width;
    vp->height = view->height;
  }
  if ((rc = sw__vp_set_view(vp, &cam, diag)) != 0)
    return rc;
  if ((rc = sw__vp_check(diag, vpRenderClassifiedVolume(vp->vpc),
                         "vpRenderClassifiedVolume")) != 0)
    return rc;

  sw_image *img = NULL;
  if ((rc = sw_image_create(&img, view->width, view->height, ch, diag)) != 0)
    return rc;
  size_t row_len = (size_t)view->width * ch;
  for (int y = 0; y < view->height; y++) {
    const unsigned char *src =
        vp->pixels + (size_t)(view->height - 1 - y) * row_len;
    float *dst = img->px + (size_t)y * row_len;
    for (size_t x = 0; x < row_len; x++)
      dst[x] = src[x] / 255.0f;
  }
  *out = img;
  return 0;
}

void
sw_vp_free(sw_vp *vp)
{
  if (!vp)
    return;
  if (vp->vpc)
    vpDestroyContext(vp->vpc);
  free(vp->opacity_table);
  free(vp->color_table);
  free(vp->weight_table);
  free(vp->palette_index);
  free(vp->pixels);
  free(vp);
}
