/* seeds.c: writes the committed seed corpora of the fuzz targets
 * (tests/fuzz/corpus/TARGET/): valid inputs of every kind each target
 * parses, made with the library's own encoders.  Run by `make fuzz-seeds`. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#include "sw_dicom.h"
#include "sw_nifti.h"
#include "sw_orient.h"
#include "sw_proto.h"
#include "sw_renderer.h"

static void
put(const char *target, const char *name, const void *p, size_t n)
{
  char path[512];
  snprintf(path, sizeof path, "tests/fuzz/corpus/%s", target);
  mkdir("tests/fuzz/corpus", 0755);
  mkdir(path, 0755);
  snprintf(path, sizeof path, "tests/fuzz/corpus/%s/%s", target, name);
  FILE *f = fopen(path, "wb");
  if (f == NULL || fwrite(p, 1, n, f) != n) {
    perror(path);
    exit(1);
  }
  fclose(f);
}

/* The payload of the single message in b (after its 16-byte header). */
static void
put_payload(const char *target, const char *name, const sw_msgbuf *b)
{
  put(target, name, b->p + SW_PROTO_HEADER_SIZE, b->n - SW_PROTO_HEADER_SIZE);
}

int
main(void)
{
  sw_diag d;
  sw_volume *vol;
  sw_tf *tf;
  const char *tftext = "# seed\n0 0 0\n40 0 0\n80 0.1 0.5\n255 0.8 1\n";
  if (sw_volume_phantom(&vol, 12, &d) || sw_tf_parse(&tf, tftext, strlen(tftext), "s", &d)) {
    fprintf(stderr, "%s\n", d.msg);
    return 1;
  }
  put("fuzz_tf", "gray.tf", tftext, strlen(tftext));
  const char *rgb = "0 0 0 0 0\n10 0.5 1 0.5 0.25 # c\n\n20 1 1 1 1\n";
  put("fuzz_tf", "rgb.tf", rgb, strlen(rgb));

  sw_render_opts o = { .shade = 1, .threads = 1 };
  sw_renderer *r;
  if (sw_renderer_create(&r, vol, tf, &o, &d)) {
    fprintf(stderr, "%s\n", d.msg);
    return 1;
  }
  const sw_encoding *e;
  sw_renderer_encoding(r, 2, &e, &d);
  sw_msgbuf b, all;
  sw_msgbuf_init(&b);
  sw_msgbuf_init(&all);
  uint32_t idx[8];
  size_t cnt = 0;
  for (uint32_t k = 0; k < e->nrows && cnt < 8; k++)
    if (e->rows[k].nruns)
      idx[cnt++] = k;
  sw_proto_encode_rows(&b, 1, e, idx, cnt, 1, 6, &d);
  put_payload("fuzz_rows", "rows-shaded", &b);
  sw_msgbuf_clear(&b);
  sw_proto_encode_rows(&b, 1, e, idx, cnt, 0, 6, &d);
  put_payload("fuzz_rows", "rows", &b);
  sw_msgbuf_clear(&b);

  float px[4 * 3 * 2];
  for (int i = 0; i < 24; i++)
    px[i] = (float)i / 24.0f;
  sw_msg_strip st = { 3, 5, 4, 3, 1.5, 99, px, 0.0, 0.0, SW_STRIP_BODY_ZLIB, 0, 0 };
  sw_proto_encode_strip(&b, 7, &st, 6, &d);
  put_payload("fuzz_strip", "strip", &b);
  sw_msgbuf_clear(&b);
  /* Its body in a local worker's shared ring (sw_shmring.h): a place, not floats. */
  sw_proto_encode_strip_shm(&b, 7, &st, 4096, &d);
  put_payload("fuzz_strip", "strip-shm", &b);
  sw_msgbuf_clear(&b);
  sw_proto_encode_strip(&b, 7, &st, SW_PROTO_LEVEL_RAW, &d);   /* raw body (protocol 6) */
  put_payload("fuzz_strip", "strip-raw", &b);
  sw_msgbuf_clear(&b);
  /* Run-coded (protocol 7): transparent pixels among the others. */
  float rpx[4 * 3 * 2];
  memcpy(rpx, px, sizeof rpx);
  memset(rpx + 3, 0, 2 * 3 * sizeof *rpx);
  memset(rpx + 15, 0, 3 * sizeof *rpx);
  sw_msg_strip rst = st;
  rst.data = rpx;
  sw_proto_encode_strip(&b, 7, &rst, SW_PROTO_LEVEL_RUNS, &d);
  put_payload("fuzz_strip", "strip-runs", &b);
  sw_msgbuf_clear(&b);

  /* A band of a 4-wide, 2-row strip into a 6x4 image: two rows of runs. */
  float bimg[6 * 4 * 3];
  for (int i = 0; i < 72; i++)
    bimg[i] = (float)i / 72.0f;
  sw_band_run bruns[2] = { { 1, 4 }, { 0, 6 } };
  sw_msg_band band = { .strip = st, .warp_ms = 0.25, .image_width = 6, .image_height = 4,
                       .y0 = 1, .y1 = 3, .runs = bruns, .border = px, .image = bimg };
  band.strip.data = NULL;
  sw_proto_encode_band(&b, 7, &band, 6, &d);
  put_payload("fuzz_band", "band", &b);
  sw_msgbuf_clear(&b);
  sw_proto_encode_band_shm(&b, 7, &band, 8192, &d);
  put_payload("fuzz_band", "band-shm", &b);
  sw_msgbuf_clear(&b);
  sw_proto_encode_band(&b, 7, &band, SW_PROTO_LEVEL_RAW, &d);
  put_payload("fuzz_band", "band-raw", &b);
  sw_msgbuf_clear(&b);
  sw_msg_band rband = band;
  rband.border = rpx;
  float rimg[6 * 4 * 3];
  memcpy(rimg, bimg, sizeof rimg);
  memset(rimg + 6 * 3 + 3, 0, 2 * 3 * sizeof *rimg);
  rband.image = rimg;
  sw_proto_encode_band(&b, 7, &rband, SW_PROTO_LEVEL_RUNS, &d);
  put_payload("fuzz_band", "band-runs", &b);
  sw_msgbuf_clear(&b);

  /* A coordinator-side conversation as a worker would send it, and one a
   * coordinator would send (first byte: chunking and role). */
  sw_msg_hello h = { SW_PROTO_VERSION, "seed", 2, 2, 1.0, { 0 } };
  memset(h.nonce, 4, sizeof h.nonce);
  sw_msg_auth a;
  memset(a.mac, 7, sizeof a.mac);
  uint8_t lead = 3;
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = lead;
  sw_proto_encode_hello(&all, 0, &h, &d);
  sw_proto_encode_auth(&all, 0, &a, &d);
  sw_proto_encode_strip(&all, 7, &st, 6, &d);
  sw_proto_encode_band(&all, 7, &band, 6, &d);
  sw_proto_encode_strip(&all, 7, &st, SW_PROTO_LEVEL_RAW, &d);
  sw_proto_encode_strip(&all, 7, &rst, SW_PROTO_LEVEL_RUNS, &d);
  sw_msg_heartbeat hb = { 1.0, 0.5 };
  sw_proto_encode_heartbeat(&all, 0, &hb, &d);
  put("fuzz_proto", "from-worker", all.p, all.n);
  sw_msgbuf_clear(&all);
  all.p[all.n++] = 0x80 | 5;
  sw_msg_challenge ch;
  memset(ch.nonce, 3, sizeof ch.nonce);
  sw_proto_encode_challenge(&all, 0, &ch, &d);
  sw_proto_encode_auth_ok(&all, 0, &a, &d);
  sw_msg_scene sc;
  memset(&sc, 0, sizeof sc);
  sw_proto_scene_set_classifier(&sc, sw_renderer_classifier(r));
  sc.dims[0] = sc.dims[1] = sc.dims[2] = 12;
  sc.spacing[0] = sc.spacing[1] = sc.spacing[2] = 1;
  sc.type = SW_TYPE_UINT8;
  sc.shade = 1;
  sc.depth = 1;
  sc.substeps = 1;
  sc.stop_alpha = 0.995;
  sc.supersample = 1;
  sw_proto_encode_scene(&all, 0, &sc, &d);
  sw_proto_encode_rows(&all, 1, e, idx, cnt, 1, 6, &d);
  sw_strip_range sr[2] = { { 0, 4 }, { 6, 9 } };
  sw_msg_frame fr = { .view = { 30, 20, 16, 16, 1 }, .axis = 2, .nstrips = 2, .strips = sr };
  sw_proto_encode_frame(&all, 1, &fr, &d);
  fr.flags = SW_FRAME_BANDS;   /* answered by BANDs (protocol 4) */
  sw_proto_encode_frame(&all, 2, &fr, &d);
  fr.flags = SW_FRAME_BANDS | SW_FRAME_STORED;   /* stored (protocol 5) */
  sw_proto_encode_frame(&all, 3, &fr, &d);
  fr.flags = SW_FRAME_RAW;   /* raw bodies (protocol 6) */
  sw_proto_encode_frame(&all, 4, &fr, &d);
  fr.flags = 0;
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "from-coordinator", all.p, all.n);
  /* The same scene rotated, cropped and cut by two clip planes (the
   * appended blocks, sw_proto_scene.h). */
  sw_msgbuf_clear(&all);
  all.p[all.n++] = 0x80 | 5;
  sw_proto_encode_challenge(&all, 0, &ch, &d);
  sw_proto_encode_auth_ok(&all, 0, &a, &d);
  sc.rotated = 1;
  for (int i = 0; i < 3; i++)
    sc.rot[i][(i + 1) % 3] = 1;
  sc.cropped = 1;
  sc.crop_centre[1] = 2.5;
  sc.crop_diag = 25;
  sc.nclip = 2;
  const double planes[2][4] = { { 0.6, 0, 0.8, -1.5 }, { 0, -1, 0, 3 } };
  memcpy(sc.clip, planes, sizeof planes);
  sw_proto_encode_scene(&all, 0, &sc, &d);
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "from-coordinator-clipped", all.p, all.n);

  /* m1 binary swap: PEER_PORT from a worker; PEERS and a SWAP FRAME from
   * the coordinator; a peer connection's messages from each end (first
   * byte 0x20: a peer role, with 0x80 the accepting end). */
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 4;
  sw_proto_encode_hello(&all, 0, &h, &d);
  sw_proto_encode_auth(&all, 0, &a, &d);
  sw_msg_peer_port pp = { 40001 };
  sw_proto_encode_peer_port(&all, 0, &pp, &d);
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "from-worker-peer-port", all.p, all.n);
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 0x80 | 6;
  sw_proto_encode_challenge(&all, 0, &ch, &d);
  sw_proto_encode_auth_ok(&all, 0, &a, &d);
  sw_peer_addr pa[3] = { { 1, 40001, "10.0.0.1" }, { 2, 40002, "10.0.0.2" },
                         { 4, 40004, "::1" } };
  sw_msg_peers peers = { 2, 3, pa };
  sw_proto_encode_peers(&all, 0, &peers, &d);
  uint32_t ranks[4] = { 4, 2, 1, 3 };
  sw_msg_frame sf = { .view = { 30, 20, 16, 16, 1 }, .axis = 2, .mode = SW_FRAME_SWAP,
                      .lo = 2, .hi = 7, .nstrips = 2, .strips = sr, .nranks = 4,
                      .ranks = ranks };
  sw_proto_encode_frame(&all, 2, &sf, &d);
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "from-coordinator-swap", all.p, all.n);
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 0x80 | 0x20 | 2;
  sw_msg_peer_hello ph = { 2, { 0 } };
  memset(ph.nonce, 5, sizeof ph.nonce);
  sw_proto_encode_peer_hello(&all, 0, &ph, &d);
  sw_msg_peer_auth pauth = { 2, { 0 } };
  memset(pauth.mac, 9, sizeof pauth.mac);
  sw_proto_encode_peer_auth(&all, 0, &pauth, &d);
  sw_proto_encode_strip(&all, 2, &st, 6, &d);
  sw_proto_encode_heartbeat(&all, 0, &hb, &d);
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "peer-from-connector", all.p, all.n);
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 0x20 | 7;
  pauth.id = 4;
  ph.id = 4;
  memset(ph.nonce, 6, sizeof ph.nonce);
  sw_proto_encode_peer_challenge(&all, 0, &ph, &d);
  sw_proto_encode_peer_auth(&all, 0, &pauth, &d);
  sw_proto_encode_strip(&all, 2, &st, 6, &d);
  sw_msg_error er = { SW_EPROTO, "peer: round 1 strip of the wrong size" };
  sw_proto_encode_error(&all, 0, &er, &d);
  sw_proto_encode_empty(&all, SW_MSG_BYE, 0, &d);
  put("fuzz_proto", "peer-from-acceptor", all.p, all.n);
  /* The reflection once reported: a stranger's HELLO named as a peer
   * label, its AUTH a peer port's answer; and an acceptor proving itself
   * before its challenge. */
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 3;
  sw_msg_hello hr = h;
  snprintf(hr.name, sizeof hr.name, "peer-accept:0");
  sw_proto_encode_hello(&all, 0, &hr, &d);
  sw_proto_encode_auth(&all, 0, &a, &d);
  sw_proto_encode_peer_port(&all, 0, &pp, &d);
  put("fuzz_proto", "reflection-hello", all.p, all.n);
  sw_msgbuf_clear(&all);
  sw_msgbuf_reserve(&all, 1);
  all.p[all.n++] = 0x20 | 7;
  sw_proto_encode_peer_auth(&all, 0, &pauth, &d);
  sw_proto_encode_peer_challenge(&all, 0, &ph, &d);
  sw_proto_encode_strip(&all, 2, &st, 6, &d);
  put("fuzz_proto", "peer-proof-first", all.p, all.n);

  /* NRRD: attached raw and gzip; MetaImage: attached raw and zlib. */
  unsigned char vox[2 * 3 * 2];
  for (int i = 0; i < 12; i++)
    vox[i] = (unsigned char)(i * 20);
  char hdr[512];
  int hn = snprintf(hdr, sizeof hdr,
                    "NRRD0004\n# seed\ntype: uint8\ndimension: 3\nsizes: 2 3 2\n"
                    "spacings: 1 1 2\nencoding: raw\n\n");
  unsigned char file[1024];
  memcpy(file, hdr, (size_t)hn);
  memcpy(file + hn, vox, sizeof vox);
  put("fuzz_nrrd", "raw.nrrd", file, (size_t)hn + sizeof vox);
  hn = snprintf(hdr, sizeof hdr,
                "NRRD0005\ntype: short\ndimension: 3\nsizes: 2 3 1\nendian: big\n"
                "space directions: (1,0,0) (0,1,0) (0,0,3)\nencoding: gzip\n\n");
  memcpy(file, hdr, (size_t)hn);
  z_stream zs;
  memset(&zs, 0, sizeof zs);
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  zs.next_in = vox;
  zs.avail_in = sizeof vox;
  zs.next_out = file + hn;
  zs.avail_out = (uInt)(sizeof file - (size_t)hn);
  deflate(&zs, Z_FINISH);
  size_t zn = sizeof file - (size_t)hn - zs.avail_out;
  deflateEnd(&zs);
  put("fuzz_nrrd", "gzip.nrrd", file, (size_t)hn + zn);
  hn = snprintf(hdr, sizeof hdr,
                "ObjectType = Image\nNDims = 3\nDimSize = 2 3 2\nElementType = MET_UCHAR\n"
                "ElementSpacing = 1 1 1.5\nBinaryData = True\nElementDataFile = LOCAL\n");
  memcpy(file, hdr, (size_t)hn);
  memcpy(file + hn, vox, sizeof vox);
  put("fuzz_mhd", "raw.mha", file, (size_t)hn + sizeof vox);
  hn = snprintf(hdr, sizeof hdr,
                "ObjectType = Image\nNDims = 3\nDimSize = 3 2 1\nElementType = MET_SHORT\n"
                "BinaryDataByteOrderMSB = True\nCompressedData = True\nElementDataFile = LOCAL\n");
  memcpy(file, hdr, (size_t)hn);
  uLongf dn = sizeof file - (uLongf)hn;
  compress2(file + hn, &dn, vox, 12, 6);
  put("fuzz_mhd", "zlib.mha", file, (size_t)hn + dn);

  /* Issue 9's hostile inputs (tests/hostile has them as files too): spacings
   * the factorization cannot use, a CompressedDataSize that disagrees with
   * the data, value spans that overflow, more workers than a run may have. */
  static const char *const sp_nrrd[] = {
    "spacings: 1e-320 1 1\n", "spacings: 1e-30 1 1e30\n", "spacings: 1 1 101\n",
    "space directions: (1e-30,0,0) (0,1,0) (0,0,1e30)\n",
  };
  for (size_t i = 0; i < sizeof sp_nrrd / sizeof sp_nrrd[0]; i++) {
    char name[32];
    hn = snprintf(hdr, sizeof hdr, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 3 2\n%s"
                  "encoding: raw\n\n", sp_nrrd[i]);
    memcpy(file, hdr, (size_t)hn);
    memcpy(file + hn, vox, sizeof vox);
    snprintf(name, sizeof name, "hostile-spacing-%zu.nrrd", i);
    put("fuzz_nrrd", name, file, (size_t)hn + sizeof vox);
  }
  hn = snprintf(hdr, sizeof hdr,
                "ObjectType = Image\nNDims = 3\nDimSize = 2 3 2\nElementType = MET_UCHAR\n"
                "ElementSpacing = 1e-320 1 1e30\nElementDataFile = LOCAL\n");
  memcpy(file, hdr, (size_t)hn);
  memcpy(file + hn, vox, sizeof vox);
  put("fuzz_mhd", "hostile-spacing.mha", file, (size_t)hn + sizeof vox);
  hn = snprintf(hdr, sizeof hdr,
                "ObjectType = Image\nNDims = 3\nDimSize = 2 3 2\nElementType = MET_UCHAR\n"
                "CompressedData = True\nCompressedDataSize = 999\nElementDataFile = LOCAL\n");
  memcpy(file, hdr, (size_t)hn);
  dn = sizeof file - (uLongf)hn;
  compress2(file + hn, &dn, vox, 12, 6);
  put("fuzz_mhd", "hostile-csize.mha", file, (size_t)hn + dn);
  const char *tf308 = "-1e308 0 0\n1e308 1 1\n";
  put("fuzz_tf", "hostile-1e308.tf", tf308, strlen(tf308));
  const char *tfmax = "-1.7976931348623157e308 0 0 0 0\n1.7976931348623157e308 1 1 1 1\n";
  put("fuzz_tf", "hostile-max.tf", tfmax, strlen(tfmax));
  char hosts[256];
  size_t hl = 0;
  for (int i = 0; i < 10; i++)
    hl += (size_t)snprintf(hosts + hl, sizeof hosts - hl, "h%d:64\n", i);
  put("fuzz_hosts", "hostile-640-workers", hosts, hl);

  sw_msgbuf_free(&b);
  sw_msgbuf_free(&all);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
  /* The clinical readers: a small oriented volume as NIfTI-1, NIfTI-2 and
   * one DICOM slice (raw and RLE), written by the same libraries. */
  {
    sw_volume *cv;
    if (sw_volume_create(&cv, 6, 5, 1, SW_TYPE_INT16, &d) != 0)
      return 1;
    for (size_t i = 0; i < cv->nvoxels; i++)
      ((int16_t *)cv->data)[i] = (int16_t)(i * 37 - 500);
    sw_volume_update_range(cv, &d);
    double axes[3][3] = { { -0.5, 0, 0 }, { 0, 0, -0.75 }, { 0, 2, 0 } }, org[3] = { 1, 2, 3 };
    sw_orient_set(cv, axes, org, &d);
    static const struct { const char *name; int version; sw_nifti_form form; } nf[] = {
      { "sform1.nii", 1, SW_NIFTI_SFORM }, { "qform2.nii", 2, SW_NIFTI_QFORM },
      { "none1.nii", 1, SW_NIFTI_NOFORM } };
    for (size_t i = 0; i < sizeof nf / sizeof nf[0]; i++) {
      char path[256];
      snprintf(path, sizeof path, "tests/fuzz/corpus/fuzz_nifti/%s", nf[i].name);
      mkdir("tests/fuzz/corpus/fuzz_nifti", 0755);
      if (sw_nifti_write(cv, path, nf[i].version, nf[i].form, &d) != 0) {
        fprintf(stderr, "%s\n", d.msg);
        return 1;
      }
    }
    static const struct { const char *dir; sw_dicom_syntax ts; } df[] = {
      { "tests/fuzz/corpus/fuzz_dicom/raw", SW_DICOM_RAW },
      { "tests/fuzz/corpus/fuzz_dicom/rle", SW_DICOM_RLE } };
    mkdir("tests/fuzz/corpus/fuzz_dicom", 0755);
    for (size_t i = 0; i < sizeof df / sizeof df[0]; i++) {
      /* One slice per folder, then moved to a file of the target's corpus. */
      mkdir(df[i].dir, 0755);
      sw_dicom_write_opts wo = { df[i].ts, 1, -1024, 0 };
      char from[256], to[256];
      snprintf(from, sizeof from, "%s/slice_0000.dcm", df[i].dir);
      snprintf(to, sizeof to, "%s.dcm", df[i].dir);
      if (sw_dicom_write_series(cv, df[i].dir, &wo, &d) != 0 || rename(from, to) != 0 ||
          rmdir(df[i].dir) != 0) {
        fprintf(stderr, "%s\n", d.msg);
        return 1;
      }
    }
    sw_volume_free(cv);
  }
  return 0;
}
