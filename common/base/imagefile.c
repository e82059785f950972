/* imagefile.c: an image to the file its name says (sw_imagefile.h). */
#include "sw_imagefile.h"

#include "sw_file.h"

int
sw_imagefile_write(const sw_image *img, const char *path, int bits, sw_diag *diag)
{
  if (img == NULL || path == NULL)
    return sw_diag_set(diag, SW_EINVAL, "sw_imagefile_write: NULL argument");
  if (sw_file_has_ext(path, ".png"))
    return sw_png_write(img, path, img->channels == 1 ? bits : 8, diag);
  if (sw_file_has_ext(path, ".pfm"))
    return sw_pfm_write(img, path, diag);
  return sw_diag_set(diag, SW_EINVAL,
                     "%s: unknown image type (the name must end in .png or .pfm)",
                     path);
}
