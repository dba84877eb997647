/* cls_acquire.h — the acquire module: input of measurements. IES TM-25-13 ray files (reader
 * and writer), camera measurement sets (manifest, raw images, dark frames, HDR merge) and
 * the simulator that writes them. IES and EULUMDAT files are the photometry module's
 * (cls_photometry.h). Depends on core only.
 *
 * TM-25 conventions (docs/TM25.md): little-endian; positions in the file are millimetres
 * and become metres here; directions are normalised on reading; each ray's flux is the
 * luminous flux column when present (quantity luminance, lm), else the radiant one (W).
 * The ray block is located from the end of the file (real files carry padding that the
 * header sizes do not account for) and must not overlap the header. */
#ifndef CLS_ACQUIRE_H
#define CLS_ACQUIRE_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
    CLS_TM25_FLAG_POSITION = 0, CLS_TM25_FLAG_DIRECTION, CLS_TM25_FLAG_RADIANT,
    CLS_TM25_FLAG_WAVELENGTH, CLS_TM25_FLAG_LUMINOUS, CLS_TM25_FLAG_STOKES,
    CLS_TM25_FLAG_TRISTIMULUS, CLS_TM25_FLAG_SPECTRUM_INDEX, CLS_TM25_NFLAGS
};
#define CLS_TM25_NTEXT 9

/* Everything the header region of a TM-25 file says, decoded. Strings are UTF-8. */
typedef struct cls_tm25_header {
    int32_t version;            /* 2013 */
    int32_t creation_method;    /* 0 simulation, 1 measurement */
    double header_flux_lm;      /* NaN when unknown */
    double header_flux_W;       /* NaN when unknown */
    uint64_t rays;
    char date[29];
    int32_t start_position;     /* ray start position code 0..7 */
    int32_t spectrum_type;      /* 0..4 */
    double single_wavelength_nm, min_wavelength_nm, max_wavelength_nm;
    int32_t n_spectral_tables;
    int32_t n_extra;            /* additional ray items (columns) */
    int32_t text_size;          /* bytes of the additional text block */
    int32_t flags[CLS_TM25_NFLAGS];
    char *text[CLS_TM25_NTEXT]; /* name, manufacturer, model creator, ray-file creator,
                                   equipment, camera, source operation, additional info,
                                   data reference (owned by the reader) */
    char **extra_names;         /* n_extra column names (owned by the reader) */
    /* derived */
    int record_floats;          /* float32 columns per ray */
    uint64_t ray_offset;        /* byte offset of the first ray (from the end) */
    uint64_t header_end;        /* where the header sizes say the rays start */
    uint64_t file_size;
} cls_tm25_header;

typedef struct cls_tm25_reader cls_tm25_reader;

/* Opens and checks a TM-25 file: magic, flags and their rules, sizes. No rays are read. */
cls_status cls_tm25_open(cls_tm25_reader **out, cls_ctx *ctx, const char *path);
void cls_tm25_close(cls_tm25_reader *r);
const cls_tm25_header *cls_tm25_get_header(const cls_tm25_reader *r);
/* Quantity of the flux each ray carries (luminance if a luminous flux column exists). */
cls_quantity cls_tm25_quantity(const cls_tm25_reader *r);
/* The additional text block (UTF-8, "" when the file has none; owned by the reader). */
const char *cls_tm25_additional_text(const cls_tm25_reader *r);
/* Reads the next rays (at most max) in metres, unit directions; *n = 0 at the end.
 * Rejects NaN/infinite values, negative flux, zero directions with file and ray index. */
cls_status cls_tm25_read(cls_tm25_reader *r, cls_ray *out, size_t max, size_t *n);
/* Back to the first ray (of the range, when one is set). */
cls_status cls_tm25_rewind(cls_tm25_reader *r);
/* Reads only rays [first, end) of the file from now on (0-based; end at most the header's
 * count), starting at `first`: one process's share of a file that several read
 * (docs/SCALE.md). Rewinds. */
cls_status cls_tm25_set_range(cls_tm25_reader *r, uint64_t first, uint64_t end);
/* The reader as a ray stream (cls_geom.h's cls_ray_source) for the resampler and the
 * verification: *rs borrows r, which must outlive it; `name` is for messages. */
void cls_tm25_ray_source(cls_ray_source *rs, cls_tm25_reader *r, const char *name);

/* Sums over every ray, in one streaming pass (from the current position to the end). */
typedef struct cls_tm25_summary {
    uint64_t rays;
    double flux_lm, flux_W;     /* NaN when the file has no such column */
    cls_box bbox;               /* start positions, metres */
} cls_tm25_summary;
cls_status cls_tm25_scan(cls_tm25_reader *r, cls_tm25_summary *out);

/* Writing. The file appears under `path` only when cls_tm25_writer_finish succeeds. */
typedef struct cls_tm25_write_info {
    cls_quantity quantity;      /* which flux column to write (luminous or radiant) */
    int32_t creation_method;    /* 0 simulation */
    const char *name, *manufacturer, *creator, *additional_info; /* may be NULL */
} cls_tm25_write_info;
typedef struct cls_tm25_writer cls_tm25_writer;
cls_status cls_tm25_writer_open(cls_tm25_writer **out, cls_ctx *ctx, const char *path,
                                const cls_tm25_write_info *info);
/* Appends rays (metres in, millimetres in the file). */
cls_status cls_tm25_writer_write(cls_tm25_writer *w, const cls_ray *rays, size_t n);
/* Writes the final ray count and header flux, closes, renames into place, frees w. */
cls_status cls_tm25_writer_finish(cls_tm25_writer *w);
/* Abandons the file (removes the temporary), frees w. Accepts NULL. */
void cls_tm25_writer_abort(cls_tm25_writer *w);

/* ---------------------------------------------------------------- images */

/* Reads a scanline or tiled OpenEXR image (first part) as luminance: the Y channel, or
 * 0.2126 R + 0.7152 G + 0.0722 B. *out (w*h floats, row 0 at the top) is the caller's to
 * free(). Errors name the file. */
cls_status cls_image_read_exr(float **out, int *w, int *h, cls_ctx *ctx, const char *path);
/* The receiver-plane geometry a plane image states in its header (clsPlaneZ, clsSize, clsUnit:
 * what `cls render --plane` writes, export/plane.c; docs/RENDER.md): `found` 0 when it has none (a
 * camera render, or another program's EXR); unit "" when not stated. */
typedef struct cls_image_plane { int found; double z_m, size_m; char unit[16]; } cls_image_plane;
cls_status cls_image_exr_plane(cls_ctx *ctx, const char *path, cls_image_plane *out);

/* ---------------------------------------------------------------- camera measurement sets */

/* A camera-goniophotometer measurement set (docs/MEASUREMENT_SET.md): a directory with
 * `manifest.json` and image files. Paths inside are relative to the set directory; the
 * reader resolves them (the strings below are the resolved paths). Everything is owned by
 * the set and freed by cls_mset_free. */
typedef struct cls_mset_exposure {
    char *file;        /* raw image: 16-bit PNG/TIFF (linear counts) or float EXR */
    double exposure_s; /* > 0 */
    double gain;       /* analog gain, > 0 (1 = the camera's unity) */
    char *dark;        /* dark frame for this exposure (same size as the sensor) */
} cls_mset_exposure;

/* One lamp position: the goniometer angles and the exposure bracket. `roi` is the sensor
 * window the images hold (x0, y0, w, h in sensor pixels); the full sensor when absent. */
typedef struct cls_mset_frame {
    double outer_deg, inner_deg;
    int roi[4];
    size_t n_exposures;
    cls_mset_exposure *exposures;
} cls_mset_frame;

/* One image of the calibration target at goniometer angles (A, B). */
typedef struct cls_mset_target_frame {
    double outer_deg, inner_deg;
    cls_mset_exposure image;
} cls_mset_target_frame;

typedef struct cls_mset {
    char *dir;
    char *manifest_path;
    char *name;
    /* goniometer */
    char *gonio_type;             /* "lamp-rotating-two-axis" (the one supported type) */
    double outer_range_deg[2];    /* allowed angles; frames outside are an error */
    double inner_range_deg[2];
    double nominal_distance_m;    /* camera centre to goniometer centre, nominal */
    /* camera */
    char *camera_model;
    int width, height;            /* sensor (px) */
    double pixel_pitch_m;         /* > 0 */
    double focal_length_m;        /* nominal lens focal length; f_px = focal / pitch */
    int bit_depth;                /* ADC bits (12): raw values are 0 .. 2^bits - 1 */
    double saturation_dn;         /* raw values >= this are saturated */
    double conversion_gain_e_per_dn; /* electrons per DN at gain 1 */
    double read_noise_dn;         /* read noise (DN rms at gain 1) */
    int dark_frames_averaged;     /* frames averaged into each dark file (>= 1) */
    /* lamp */
    char *lamp_description;
    cls_box lamp_envelope;        /* mechanical envelope in the lamp frame (m) */
    cls_quantity quantity;
    /* calibration target: a chessboard, inner corners cols x rows, square size; its corner
     * (i, j) lies at board coordinates (i*square, j*square, 0), and board -> lamp frame is
     * X_L = R X_B + t (the plate sits in the lamp's seat) */
    int target_cols, target_rows;
    double target_square_m;
    double target_R[9], target_t[3];
    size_t n_target_frames;
    cls_mset_target_frame *target_frames;
    /* lamp frames */
    size_t n_frames;
    cls_mset_frame *frames;
    /* photometric reference: a luminance standard filling the field of view */
    double reference_luminance;   /* cd/m^2 */
    double reference_rel_uncertainty; /* 1-sigma, relative */
    size_t n_flat;
    cls_mset_exposure *flat;
    struct cls_dark_cache *dark_cache; /* internal: decoded dark frames, shared by the threads
                                          that merge brackets (cls_mset_read makes it; NULL
                                          for a set built by hand: darks are then re-read) */
} cls_mset;

/* Reads and checks manifest.json in `dir` (syntax errors give line and column; unknown keys
 * are warnings; angles outside the ranges, missing images, absurd numbers are errors naming
 * the field). Images are not opened here. */
cls_status cls_mset_read(cls_mset **out, cls_ctx *ctx, const char *dir);
void cls_mset_free(cls_mset *set);
/* Writes `set` as dir/manifest.json (paths written relative to dir; temporary file and
 * rename). Used by the simulator. */
cls_status cls_mset_write(cls_ctx *ctx, const char *dir, const cls_mset *set);

/* Raw image I/O (libpng, libtiff, OpenEXR): PNG/TIFF of 16 bits (or fewer, widened; TIFF
 * also 32-bit float) or float EXR, one channel, the stored values (a colour image is an error). `expect_w/h` > 0: a different size is an error that
 * names the file and both sizes. */
cls_status cls_raw_read(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h);
/* Writes 16-bit PNG or TIFF (by the name's .png/.tif/.tiff; values rounded half up and
 * clamped to 0..65535) or, for a path ending in .exr, float EXR; through a temporary file
 * and rename. */
cls_status cls_raw_write(cls_ctx *ctx, const char *path, const cls_image *im);

/* Linear HDR merge of one bracket (raw counts, not a response curve): for each pixel, each
 * exposure gives rate = (raw - dark) / (t g) in DN/s at gain 1 with variance
 * (max(raw - dark, 0) g / K_e + sigma_r^2 (1 + 1/n_dark)) / (t g)^2; saturated values
 * (raw >= saturation) and near-dark ones (raw - dark < 3 sigma_r) are excluded and the rest
 * averaged with inverse-variance weights — except where the longest non-saturated exposure
 * is itself near dark: then it alone is kept (a dark pixel keeps its most precise value).
 * Pixels with no usable exposure get rate NaN. */
typedef struct cls_hdr_params {
    double saturation_dn, conversion_gain_e_per_dn, read_noise_dn;
    int dark_frames_averaged;
} cls_hdr_params;
typedef struct cls_hdr {
    int w, h;
    float *rate;     /* DN/s at gain 1, dark subtracted; NaN = no usable exposure */
    float *var;      /* its variance */
    size_t n_valid, n_saturated; /* pixels merged; pixels saturated in every exposure */
} cls_hdr;
void cls_hdr_free(cls_hdr *h);
/* In-memory merge: n raw images and darks of w x h (darks already cropped to the window). */
cls_status cls_hdr_merge(cls_hdr *out, cls_ctx *ctx, const cls_hdr_params *hp, size_t n,
                         const cls_image *raw, const cls_image *dark, const double *exposure_s,
                         const double *gain);
/* Reads and merges a bracket of the set: images must have the window's size, darks the
 * sensor's (cropped to the window `roi`, NULL = full sensor). `what` names the bracket in
 * messages ("frame 12"). A bracket saturated everywhere is an error. */
cls_status cls_mset_merge(cls_hdr *out, cls_ctx *ctx, const cls_mset *set,
                          const cls_mset_exposure *exps, size_t n, const int roi[4], const char *what);

/* Coverage of the sphere of directions by the lamp frames, from the nominal geometry: the
 * largest angle from any direction to the nearest frame's camera direction, and where. */
typedef struct cls_mset_coverage {
    double max_gap_deg;
    cls_vec3 worst_direction;
    double cap_spacing_deg;  /* median nearest-neighbour spacing within 20 deg of +z */
} cls_mset_coverage;
void cls_mset_coverage_of(const cls_mset *set, const cls_rig *rig, cls_mset_coverage *out);

#ifdef __cplusplus
}
#endif
#endif
