/* exr_io.h: reading and writing OpenEXR images (environment maps in, layered renders out)
 * through a C++ shim on OpenEXR 3, which decodes every compression; no exception crosses it:
 * a failure is a prt_rc_t and a one-line message naming the file. Images are float,
 * interleaved, row 0 at the top of the data window (the display window is ignored). Safe to
 * call from any number of threads at once. docs/kernels.md has the details. */
#ifndef PRT_EXR_IO_H
#define PRT_EXR_IO_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#include "prt_error.h" /* inside the block: prt_error.h has no extern "C" of its own */

/* The largest width or height a reader accepts, and the largest pixel count (both refused
 * before anything is allocated, so a damaged header cannot exhaust memory). */
#define PRT_IMAGE_MAX_SIDE 32768
#define PRT_IMAGE_MAX_PIXELS ((size_t)1 << 27)

/* The most channels prt_exr_read_channels and prt_exr_write accept in one call. */
#define PRT_EXR_MAX_CHANNELS 64

/* A float image, channels interleaved. Zero-initialise ({0}) an image before passing it to
 * a reader; free it with prt_image_free. */
typedef struct prt_image {
    int width;      /* pixels per row, >= 1 in a filled image */
    int height;     /* rows, >= 1 in a filled image */
    int channels;   /* values per pixel: 1 (Y), 3 (RGB) or 4 (RGBA) from prt_exr_read;
                       the number of names asked for from prt_exr_read_channels */
    float *pixels;  /* width*height*channels values, pixel (x, y) channel c at
                       pixels[(y*width + x)*channels + c], row 0 = top of the image */
} prt_image_t;

/* Reads the colour of an EXR file into out (zeroed or freed before; zeroed on failure): R, G,
 * B and A (4 channels), else R, G, B (3), else Y (1), as float, from any layout and compression
 * (docs/kernels.md). Returns PRT_OK, PRT_ERR_IO (cannot open or read), PRT_ERR_FORMAT (not
 * OpenEXR, truncated, corrupt), PRT_ERR_UNSUPPORTED (no usable channels, listed; subsampled or
 * chroma channels, deep data, over PRT_IMAGE_MAX_SIDE or _PIXELS), PRT_ERR_NUMERIC (NaN or
 * infinity, the pixel named), PRT_ERR_NOMEM. */
prt_rc_t prt_exr_read(const char *path, prt_image_t *out, prt_err_t *err);

/* As prt_exr_read, but reads exactly the nchannels named channels (1 <= nchannels <=
 * PRT_EXR_MAX_CHANNELS; names like "R", "diffuse.G", "depth.Z"), interleaved in the order
 * given, so out->channels = nchannels. A name the file lacks is PRT_ERR_UNSUPPORTED; bad
 * arguments (NULL or empty names) are PRT_ERR_ARG; otherwise as prt_exr_read. */
prt_rc_t prt_exr_read_channels(const char *path, size_t nchannels, const char *const *names,
                               prt_image_t *out, prt_err_t *err);

/* How a channel's values are stored in the file. */
typedef enum prt_exr_pixel {
    PRT_EXR_PIXEL_FLOAT = 0, /* 32-bit IEEE float: exact for every float value */
    PRT_EXR_PIXEL_HALF = 1,  /* 16-bit half float: rounded; beyond +-65504 becomes inf */
    PRT_EXR_PIXEL_UINT = 2   /* 32-bit unsigned integer: negatives become 0, fractions are cut */
} prt_exr_pixel_t;

/* The compression of a written file (OpenEXR's methods; PXR24, B44/B44A and DWAA/DWAB
 * lose precision, the others are lossless). */
typedef enum prt_exr_compression {
    PRT_EXR_ZIP = 0,   /* zlib, 16 scan lines a block (the default) */
    PRT_EXR_NONE = 1,  /* uncompressed */
    PRT_EXR_RLE = 2,   /* run-length */
    PRT_EXR_ZIPS = 3,  /* zlib, one scan line a block */
    PRT_EXR_PIZ = 4,   /* wavelet + Huffman */
    PRT_EXR_PXR24 = 5, /* lossy: float rounded to 24 bits, then zlib */
    PRT_EXR_B44 = 6,   /* lossy: 4x4 blocks of half (other types are stored as is) */
    PRT_EXR_B44A = 7,  /* lossy: B44 with flat blocks packed smaller */
    PRT_EXR_DWAA = 8,  /* lossy: DCT, 32 scan lines a block */
    PRT_EXR_DWAB = 9   /* lossy: DCT, 256 scan lines a block */
} prt_exr_compression_t;

/* Layout of a written file. A zeroed struct ({0}) is the default: float, ZIP, scanline,
 * data window origin (0, 0). */
typedef struct prt_exr_write_opts {
    prt_exr_pixel_t pixel_type;        /* storage type of every channel */
    prt_exr_compression_t compression; /* compression method */
    int tile_width;                    /* > 0 together with tile_height: a tiled file with
                                          tiles of this size (one level); 0: scan lines */
    int tile_height;                   /* tile rows, > 0 for a tiled file, else 0 */
    int origin_x;                      /* data window's left column (the display window is
                                          the data window) */
    int origin_y;                      /* data window's top row */
} prt_exr_write_opts_t;

/* Writes an EXR file of width x height pixels with nchannels float channels: channel k is
 * names[k] (non-empty, all different) holding planes[k][y*width + x], row 0 at the top; ZIP,
 * scan lines, float, so every value (NaN, inf) reads back bit for bit. 1 <= width, height <=
 * PRT_IMAGE_MAX_SIDE, 1 <= nchannels <= PRT_EXR_MAX_CHANNELS. Returns PRT_OK, PRT_ERR_ARG,
 * PRT_ERR_IO (a partly written file is removed), PRT_ERR_NOMEM, or PRT_ERR_INTERNAL. */
prt_rc_t prt_exr_write(const char *path, int width, int height, size_t nchannels,
                       const char *const *names, const float *const *planes, prt_err_t *err);

/* As prt_exr_write with the layout in opts (NULL: the defaults). Tile sizes must be
 * 1 .. PRT_IMAGE_MAX_SIDE and an unknown enum value is PRT_ERR_ARG. */
prt_rc_t prt_exr_write_ex(const char *path, int width, int height, size_t nchannels,
                          const char *const *names, const float *const *planes,
                          const prt_exr_write_opts_t *opts, prt_err_t *err);

/* As prt_exr_write_ex with channel k's pixel (x, y) at planes[k][(y * width + x) * strides[k]]
 * (1 <= strides[k] <= 256, else PRT_ERR_ARG): interleaved layers, such as RGB at stride 3
 * from base + 0, 1, 2, are written as they lie in memory, without a copy into planes. */
prt_rc_t prt_exr_write_strided(const char *path, int width, int height, size_t nchannels,
                               const char *const *names, const float *const *planes,
                               const size_t *strides, const prt_exr_write_opts_t *opts,
                               prt_err_t *err);

/* Frees img's pixels and zeroes it. Safe on a zeroed image, on NULL and twice. */
void prt_image_free(prt_image_t *img);

#ifdef __cplusplus
}
#endif

#endif
