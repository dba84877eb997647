/* synth_camera.c — `cls synth camera`: what a camera on a two-axis goniophotometer records of
 * a synthetic lamp (docs/MEASUREMENT_SET.md §Simulator). The rig geometry, the lens and the
 * vignetting are core/camera.c's, used here with perturbed "true" parameters; the lamp's
 * exact radiance gives the luminance each pixel sees; a sensor model (shot noise, read
 * noise, black level with a fixed pattern, dark current, 12-bit ADC) turns it into counts.
 * Everything is drawn from the seed with one cls_rng stream per image row, so a set is the
 * same whatever the thread count. The set is written into a sibling temporary directory
 * and renamed into place at the end: a failure leaves nothing behind. */
#include "cls_generators.h"

#include <dirent.h>
#include <errno.h>
#include <json-c/json.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* ---------------------------------------------------------------- the simulated rig */

#define SC_W 640                 /* sensor (px) */
#define SC_H 480
#define SC_PITCH_M 6e-6
#define SC_FOCAL_M 4.8e-3        /* nominal lens: 800 px */
#define SC_F_PX (SC_FOCAL_M / SC_PITCH_M)
#define SC_BITS 12
#define SC_SAT 4095.0
#define SC_KE 4.0                /* conversion gain, e-/DN at gain 1 */
#define SC_READ_DN 2.0
#define SC_BLACK_DN 64.0
#define SC_DSNU_DN 1.5           /* fixed-pattern offset, rms */
#define SC_DARK_DN_S 20.0        /* dark current */
#define SC_NDARK 16              /* exposures averaged into a dark frame */
#define SC_REF_CD 1000.0         /* luminance standard, certified */
#define SC_REF_REL 0.005
#define SC_CAP_DEG 15.0          /* half-angle of the dense cap around +z */
#define SC_TARGET_CONE_DEG 35.0
#define SC_RATIO 16.0            /* between successive exposures of a bracket */
#define SC_LAMP_FILL 0.70        /* brightest pixel of the shortest exposure, of full scale */
#define SC_TARGET_FILL 0.60      /* white squares of the target */
#define SC_FLAT_FILL 0.50
#define SC_NFLAT 8
#define SC_ROI_MARGIN 4
#define SC_MAX_EXPOSURES 6
#define SC_MAX_FRAMES 100000

/* chessboard: inner corners, square, white, black, background luminance */
#define SC_TGT_COLS 14           /* inner corners: the grid spans ~470 x 320 px of the 640 x 480 */
#define SC_TGT_ROWS 10           /* sensor at 0.8 m, so that the corners reach where the lens */
#define SC_TGT_SQ 0.036          /* distortion is large (k1 to ~1 %) */
#define SC_TGT_WHITE 300.0
#define SC_TGT_BLACK 15.0
#define SC_TGT_BG 60.0

#define DEG (CLS_PI / 180.0)

void cls_synth_camera_opts_default(cls_synth_camera_opts *o) {
    memset(o, 0, sizeof *o);
    o->seed = 1;
    o->cap_step_deg = 1.25;
    o->sphere_step_deg = 2.5;
    o->survey_step_deg = 0.0; /* at run time: 10 deg, or the sphere step if larger */
    o->n_target = 40;
    o->n_exposures = 3;
    o->distance_m = 0.8;
}

/* ---------------------------------------------------------------- random numbers */

/* Stream numbers: one per image row, so rows can be drawn in any order or thread. */
enum { ST_TRUTH = 0, ST_DSNU = 1, ST_DARK = 2, ST_LAMP = 3, ST_TARGET = 4, ST_FLAT = 5 };
static uint64_t stream_id(int kind, uint64_t image, uint64_t row) {
    return ((uint64_t)kind << 56) | (image << 20) | row;
}

typedef struct grng { cls_rng r; int has; double spare; } grng;

static void grng_init(grng *g, uint64_t seed, uint64_t stream) {
    cls_rng_stream(&g->r, seed, stream);
    g->has = 0;
    g->spare = 0.0;
}

static double gauss(grng *g) { /* Box-Muller, both values used */
    if (g->has) {
        g->has = 0;
        return g->spare;
    }
    double u1;
    do u1 = cls_rng_uniform(&g->r); while (!(u1 > 0.0));
    double u2 = cls_rng_uniform(&g->r);
    double m = sqrt(-2.0 * log(u1));
    g->spare = m * sin(2.0 * CLS_PI * u2);
    g->has = 1;
    return m * cos(2.0 * CLS_PI * u2);
}

/* The sensor's noise, drawn for every pixel of every image: Marsaglia's polar method, both
 * values used — the same normal distribution as gauss() without its sine and cosine (which
 * were 9 % of the simulation's CPU). The rig's true parameters and the fixed pattern keep
 * gauss(). */
static double gauss_noise(grng *g) {
    if (g->has) {
        g->has = 0;
        return g->spare;
    }
    double u, v, q;
    do {
        u = 2.0 * cls_rng_uniform(&g->r) - 1.0;
        v = 2.0 * cls_rng_uniform(&g->r) - 1.0;
        q = u * u + v * v;
    } while (!(q > 0.0 && q < 1.0));
    double m = sqrt(-2.0 * log(q) / q);
    g->spare = v * m;
    g->has = 1;
    return u * m;
}

/* Poisson: exact (Knuth) for a mean up to 30, the normal approximation above. */
static double poisson(grng *g, double lam) {
    if (!(lam > 0.0)) return 0.0;
    if (lam > 30.0) {
        double e = lam + sqrt(lam) * gauss_noise(g);
        return e > 0.0 ? e : 0.0;
    }
    double lim = exp(-lam), p = 1.0;
    int k = -1;
    do {
        k++;
        p *= cls_rng_uniform(&g->r);
    } while (p > lim);
    return (double)k;
}

/* ---------------------------------------------------------------- sensor */

typedef struct sensor {
    double p[CLS_RIG_COUNT]; /* true rig */
    float *dsnu;             /* fixed offset pattern (DN), W*H */
    float *vig;              /* vignetting at pixel centres, W*H */
    cls_vec3 *sub;           /* camera-frame directions of each pixel's 2 x 2 sub-pixel
                                samples (cls_cam_unproject, the lens only), 4*W*H; x NaN
                                where undistortion fails */
    double ref_true;         /* true luminance of the standard */
} sensor;

/* One raw value: expected signal `sig` (DN, dark subtracted) at sensor pixel `idx`. */
static float adc(grng *g, const sensor *s, size_t idx, double sig, double t, double gain) {
    double e = poisson(g, sig * SC_KE / gain);
    double raw = e * gain / SC_KE + SC_BLACK_DN + s->dsnu[idx] + SC_DARK_DN_S * t + SC_READ_DN * gauss_noise(g);
    raw = floor(raw + 0.5);
    if (raw < 0.0) raw = 0.0;
    if (raw > SC_SAT) raw = SC_SAT;
    return (float)raw;
}

static int threads_max(void) {
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}
static int thread_num(void) {
#ifdef _OPENMP
    return omp_get_thread_num();
#else
    return 0;
#endif
}

/* ---------------------------------------------------------------- progress */

typedef struct progress {
    const cls_synth_camera_opts *o;
    double base, span; /* of the current phase */
    size_t total;
    size_t done;       /* updated atomically */
    double last;
} progress;

static void prog_phase(progress *pr, double base, double span, size_t total) {
    pr->base = base;
    pr->span = span;
    pr->total = total ? total : 1;
    pr->done = 0;
}
/* Counts one unit of the phase; reports from the calling (master) thread only. */
static void prog_step(progress *pr) {
    size_t d;
#pragma omp atomic capture
    d = ++pr->done;
    if (!pr->o->progress_fn || thread_num() != 0) return;
    double f = pr->base + pr->span * (double)d / (double)pr->total;
    if (f > 1.0) f = 1.0;
    if (f - pr->last >= 0.002 || f >= 1.0) {
        pr->last = f;
        pr->o->progress_fn(pr->o->progress_user, f);
    }
}

/* ---------------------------------------------------------------- directories */

static char *path_join(const char *a, const char *b) {
    size_t na = strlen(a), nb = strlen(b);
    char *p = malloc(na + nb + 2);
    if (!p) return NULL;
    memcpy(p, a, na);
    p[na] = '/';
    memcpy(p + na + 1, b, nb + 1);
    return p;
}


/* 1 when `path` is a directory with no entries. */
/* mkdir for cls_temp_path: a temporary folder, 0755 before the umask */
static int make_dir(const char *name, void *user) {
    (void)user;
    return mkdir(name, 0755);
}

static int dir_is_empty(const char *path) {
    DIR *d = opendir(path);
    if (!d) return 0;
    struct dirent *e;
    int empty = 1;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) { empty = 0; break; }
    closedir(d);
    return empty;
}

/* ---------------------------------------------------------------- sampling */

/* Camera directions of the lamp frames: a Fibonacci spiral over the cap within
 * SC_CAP_DEG of +z with about area/step^2 points, and a Fibonacci sphere of 4 pi/step^2
 * points with those inside the cap dropped. */
/* Directions of the lamp frames, in two passes as an operator would measure:
 * 1. the survey: the whole sphere on an equal-area spiral at survey_step (make_survey);
 * 2. the dense plan (make_dense): a cap within SC_CAP_DEG of +z (the lamp frame's main
 *    emission axis) at cap_step, and the rest of the sphere at sph_step wherever a survey
 *    direction within 1.2 survey steps saw light; dark regions keep the survey's spacing. */
static size_t spiral(cls_vec3 *v, size_t n, double zmax, int skip_above_zmax, double zcut) {
    const double golden = CLS_PI * (3.0 - sqrt(5.0));
    size_t m = 0;
    for (size_t k = 0; k < n; k++) {
        double z = zmax - (zmax + 1.0) * ((double)k + 0.5) / (double)n;
        if (skip_above_zmax && z > zcut) continue;
        double r = sqrt(fmax(0.0, 1.0 - z * z)), ph = golden * (double)k;
        v[m++] = cls_v3(r * cos(ph), r * sin(ph), z);
    }
    return m;
}

static cls_vec3 *make_survey(double step, size_t *n_out) {
    double ss = step * DEG;
    size_t ns = (size_t)lround(4.0 * CLS_PI / (ss * ss));
    if (ns < 2) ns = 2;
    cls_vec3 *v = malloc(ns * sizeof *v);
    if (!v) return NULL;
    *n_out = spiral(v, ns, 1.0, 0, 1.0);
    return v;
}

static cls_vec3 *make_dense(double cap_step, double sph_step, double survey_step, const cls_vec3 *lit, size_t n_lit,
                            size_t *n_out, size_t *n_cap_out) {
    const double golden = CLS_PI * (3.0 - sqrt(5.0));
    double cz = cos(SC_CAP_DEG * DEG);
    double cs = cap_step * DEG, ss = sph_step * DEG;
    size_t nc = (size_t)lround(2.0 * CLS_PI * (1.0 - cz) / (cs * cs));
    size_t ns = (size_t)lround(4.0 * CLS_PI / (ss * ss));
    if (nc < 1) nc = 1;
    if (ns < 2) ns = 2;
    cls_vec3 *v = malloc((nc + ns) * sizeof *v);
    if (!v) return NULL;
    size_t n = 0;
    for (size_t k = 0; k < nc; k++) {
        double z = 1.0 - (1.0 - cz) * ((double)k + 0.5) / (double)nc;
        double r = sqrt(fmax(0.0, 1.0 - z * z)), ph = golden * (double)k;
        v[n++] = cls_v3(r * cos(ph), r * sin(ph), z);
    }
    double near = cos(1.2 * survey_step * DEG);
    for (size_t k = 0; k < ns; k++) {
        double z = 1.0 - 2.0 * ((double)k + 0.5) / (double)ns;
        if (z > cz) continue;
        double r = sqrt(fmax(0.0, 1.0 - z * z)), ph = golden * (double)k;
        cls_vec3 d = cls_v3(r * cos(ph), r * sin(ph), z);
        int keep = 0;
        for (size_t j = 0; j < n_lit && !keep; j++) keep = cls_v3_dot(d, lit[j]) >= near;
        if (keep) v[n++] = d;
    }
    *n_out = n;
    *n_cap_out = nc;
    return v;
}

/* Target poses: a spiral filling the cone within SC_TARGET_CONE_DEG of +z (equal area). */
static cls_vec3 target_direction(size_t k, size_t n) {
    const double golden = CLS_PI * (3.0 - sqrt(5.0));
    double th = SC_TARGET_CONE_DEG * DEG * sqrt(((double)k + 0.5) / (double)n);
    double ph = golden * (double)k + 0.3;
    return cls_v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
}

/* ---------------------------------------------------------------- windows */

static void basis_of(cls_vec3 n, cls_vec3 *a, cls_vec3 *b) {
    cls_vec3 h = fabs(n.x) < 0.7 ? cls_v3(1, 0, 0) : cls_v3(0, 1, 0);
    *a = cls_v3_norm(cls_v3_cross(n, h));
    *b = cls_v3_cross(n, *a);
}

/* The sensor window holding the image of the sphere (centre c, radius r) at angles (A, B),
 * from its projected silhouette, plus `margin`, clipped to the sensor. 0 when the sphere
 * misses the sensor. */
static int sphere_roi(const double *p, double A, double B, cls_vec3 c, double r, int roi[4]) {
    cls_vec3 C = cls_rig_camera_in_lamp(p, A, B);
    cls_vec3 d = cls_v3_sub(c, C);
    double D = cls_v3_len(d);
    if (!(D > 1.01 * r)) {
        roi[0] = roi[1] = 0;
        roi[2] = SC_W;
        roi[3] = SC_H;
        return 1;
    }
    cls_vec3 u = cls_v3_scale(d, 1.0 / D), e1, e2;
    basis_of(u, &e1, &e2);
    cls_vec3 m = cls_v3_add(C, cls_v3_scale(u, D - r * r / D));
    double rho = r * sqrt(D * D - r * r) / D;
    double x0 = 1e30, x1 = -1e30, y0 = 1e30, y1 = -1e30;
    for (int k = 0; k < 720; k++) {
        double a = 2.0 * CLS_PI * k / 720.0;
        cls_vec3 q = cls_v3_add(m, cls_v3_add(cls_v3_scale(e1, rho * cos(a)), cls_v3_scale(e2, rho * sin(a))));
        double px, py;
        if (!cls_rig_project(p, A, B, q, &px, &py)) {
            roi[0] = roi[1] = 0;
            roi[2] = SC_W;
            roi[3] = SC_H;
            return 1;
        }
        x0 = fmin(x0, px); x1 = fmax(x1, px);
        y0 = fmin(y0, py); y1 = fmax(y1, py);
    }
    double lx = floor(x0) - SC_ROI_MARGIN, hx = ceil(x1) + SC_ROI_MARGIN;
    double ly = floor(y0) - SC_ROI_MARGIN, hy = ceil(y1) + SC_ROI_MARGIN;
    if (lx < 0) lx = 0;
    if (ly < 0) ly = 0;
    if (hx > SC_W - 1) hx = SC_W - 1;
    if (hy > SC_H - 1) hy = SC_H - 1;
    if (hx < lx || hy < ly) return 0;
    roi[0] = (int)lx;
    roi[1] = (int)ly;
    roi[2] = (int)(hx - lx) + 1;
    roi[3] = (int)(hy - ly) + 1;
    return 1;
}

/* Pixels whose lines can meet the lamp box: the bounding rectangle of the projected box
 * edges (17 points per edge, so lens curvature is followed) plus 2 px. A line that misses
 * the box carries no light (the box encloses every emitting and reflecting surface).
 * Returns 0 (no culling) when a box point is behind the camera. */
static int box_rect(const double *p, double A, double B, cls_box b, double rect[4]) {
    double x0 = 1e30, x1 = -1e30, y0 = 1e30, y1 = -1e30;
    for (int e = 0; e < 12; e++) {
        int axis = e / 4, o1 = e & 1, o2 = (e >> 1) & 1;
        for (int k = 0; k <= 16; k++) {
            double f = k / 16.0, c[3];
            int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
            c[axis] = cls_v3_get(b.min, axis) + f * (cls_v3_get(b.max, axis) - cls_v3_get(b.min, axis));
            c[a1] = o1 ? cls_v3_get(b.max, a1) : cls_v3_get(b.min, a1);
            c[a2] = o2 ? cls_v3_get(b.max, a2) : cls_v3_get(b.min, a2);
            double px, py;
            if (!cls_rig_project(p, A, B, cls_v3(c[0], c[1], c[2]), &px, &py)) return 0;
            x0 = fmin(x0, px); x1 = fmax(x1, px);
            y0 = fmin(y0, py); y1 = fmax(y1, py);
        }
    }
    /* the camera inside the box sees it everywhere */
    cls_vec3 C = cls_rig_camera_in_lamp(p, A, B);
    if (C.x >= b.min.x && C.x <= b.max.x && C.y >= b.min.y && C.y <= b.max.y && C.z >= b.min.z && C.z <= b.max.z)
        return 0;
    rect[0] = x0 - 2.0;
    rect[1] = y0 - 2.0;
    rect[2] = x1 + 2.0;
    rect[3] = y1 + 2.0;
    return 1;
}

/* ---------------------------------------------------------------- rendering */

typedef struct lamp_frame {
    double A, B;
    int roi[4];
    float *L;   /* luminance per window pixel (2x2 sub-pixel mean) */
    double vlmax; /* largest V * L */
} lamp_frame;

static void render_lamp_frame(const cls_lamp *lamp, const sensor *s, lamp_frame *f) {
    cls_box box = cls_lamp_box(lamp);
    double rect[4];
    int cull = box_rect(s->p, f->A, f->B, box, rect);
    double vlmax = 0.0;
    cls_rig_pose pose; /* the frame's pose once: cls_rig_pixel_line's numbers */
    cls_rig_pose_at(&pose, s->p, f->A, f->B);
    for (int j = 0; j < f->roi[3]; j++) {
        int y = f->roi[1] + j;
        for (int i = 0; i < f->roi[2]; i++) {
            int x = f->roi[0] + i;
            float *out = &f->L[(size_t)j * f->roi[2] + i];
            if (cull && (x + 0.5 < rect[0] || x - 0.5 > rect[2] || y + 0.5 < rect[1] || y - 0.5 > rect[3])) {
                *out = 0.0f;
                continue;
            }
            double sum = 0.0;
            int n = 0;
            const cls_vec3 *d = &s->sub[4 * ((size_t)y * SC_W + x)];
            for (int q = 0; q < 4; q++) { /* sub-pixel (x + off[q % 2], y + off[q / 2]) */
                if (isnan(d[q].x)) continue;
                cls_vec3 o, w;
                cls_rig_pose_dir(&pose, d[q], &o, &w);
                sum += cls_lamp_radiance(lamp, o, w);
                n++;
            }
            double L = n ? sum / n : 0.0;
            *out = (float)L;
            double vl = L * s->vig[(size_t)y * SC_W + x];
            if (vl > vlmax) vlmax = vl;
        }
    }
    f->vlmax = vlmax;
}

/* Board -> lamp: X_L = X_B + t (R = identity): the plate sits in the lamp's seat, z = 0. */
static const double tgt_t[3] = {-0.5 * (SC_TGT_COLS - 1) * SC_TGT_SQ, -0.5 * (SC_TGT_ROWS - 1) * SC_TGT_SQ, 0.0};

/* Board coordinates where the pixel line meets the plate plane; 0 when it does not (in
 * front of the camera). */
static int board_point(const cls_rig_pose *pose, const double *p, double px, double py, double *bx, double *by) {
    cls_vec3 o, w;
    if (!cls_rig_pose_line(pose, p, px, py, &o, &w)) return 0;
    if (!(o.z > 0.0) || !(w.z > 0.0)) return 0;
    double sp = o.z / w.z; /* X = o - sp w, along the line toward the lamp */
    *bx = o.x - sp * w.x - tgt_t[0];
    *by = o.y - sp * w.y - tgt_t[1];
    return 1;
}

/* The plate's luminance as a partition of the board plane into convex regions, so that a
 * pixel (or block of pixels) whose corners all fall in one region lies wholly inside it:
 * the lines X = -2, -1, cols, cols+1 squares and Y = -2, -1, rows, rows+1 squares cut the
 * plane into 5 x 5 rectangles (unbounded outside), and the middle one, the (cols+1) x
 * (rows+1) checker squares (a = -1..cols-1, b = -1..rows-1; square (-1, -1) black), is cut
 * into its squares. The ring around
 * the checker squares is the white border, the rest the grey background. Region -1: the
 * pixel line does not meet the plate plane. */
static int band(double v, double sq, int n_inner) {
    /* 0: < -2 sq, 1: border, 2: checker squares, 3: border, 4: beyond */
    if (v < -2.0 * sq) return 0;
    if (v < -1.0 * sq) return 1;
    if (v < (n_inner + 0) * sq) return 2;
    if (v < (n_inner + 1) * sq) return 3;
    return 4;
}
static int region_of(double bx, double by) {
    int ix = band(bx, SC_TGT_SQ, SC_TGT_COLS), iy = band(by, SC_TGT_SQ, SC_TGT_ROWS);
    if (ix == 2 && iy == 2) {
        long a = (long)floor(bx / SC_TGT_SQ), b = (long)floor(by / SC_TGT_SQ);
        if (a < -1) a = -1;
        if (a > SC_TGT_COLS - 1) a = SC_TGT_COLS - 1;
        if (b < -1) b = -1;
        if (b > SC_TGT_ROWS - 1) b = SC_TGT_ROWS - 1;
        return 100 + (int)((b + 1) * (SC_TGT_COLS + 1) + (a + 1));
    }
    return ix * 5 + iy;
}
static double region_luminance(int id) {
    if (id < 0) return SC_TGT_BG;
    if (id >= 100) {
        int k = id - 100, a = k % (SC_TGT_COLS + 1) - 1, b = k / (SC_TGT_COLS + 1) - 1;
        return ((a + b) % 2 == 0) ? SC_TGT_BLACK : SC_TGT_WHITE;
    }
    int ix = id / 5, iy = id % 5;
    return (ix >= 1 && ix <= 3 && iy >= 1 && iy <= 3) ? SC_TGT_WHITE : SC_TGT_BG;
}
static int region_at(const cls_rig_pose *pose, const double *p, double px, double py) {
    double bx, by;
    return board_point(pose, p, px, py, &bx, &by) ? region_of(bx, by) : -1;
}

#define TB 8 /* block of pixels tested as a whole */

/* A deterministic 64-bit hash of a pixel, a sub-sample and the pose (splitmix64 steps). */
static uint64_t jitter_hash(uint64_t pixel, uint64_t sub, double A, double B) {
    uint64_t a, b;
    memcpy(&a, &A, sizeof a);
    memcpy(&b, &B, sizeof b);
    uint64_t z = pixel * 0x9E3779B97F4A7C15ull ^ (sub + 0x632BE59BD9B4E019ull) ^ (a * 0xBF58476D1CE4E5B9ull) ^ (b * 0x94D049BB133111EBull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Luminance image of the target (full sensor), each pixel the mean of 4 x 4 sub-pixel
 * samples. A block (then a pixel) whose four corners lie in one convex region is uniform;
 * only pixels that a region boundary crosses are sampled. `corner` holds
 * (W/TB+1)*(H/TB+1) ints. */
static void render_target(const sensor *s, double A, double B, int *corner, float *L) {
    const int nbx = (SC_W + TB - 1) / TB, nby = (SC_H + TB - 1) / TB;
    cls_rig_pose pose; /* the pose once: cls_rig_pixel_line's numbers */
    cls_rig_pose_at(&pose, s->p, A, B);
#pragma omp parallel for schedule(static)
    for (int by = 0; by <= nby; by++)
        for (int bx = 0; bx <= nbx; bx++) {
            int x = bx * TB < SC_W ? bx * TB : SC_W, y = by * TB < SC_H ? by * TB : SC_H;
            corner[by * (nbx + 1) + bx] = region_at(&pose, s->p, x - 0.5, y - 0.5);
        }
#pragma omp parallel for schedule(dynamic, 1)
    for (int by = 0; by < nby; by++) {
        int pc[(TB + 1) * (TB + 1)];
        for (int bx = 0; bx < nbx; bx++) {
            int x0 = bx * TB, y0 = by * TB;
            int x1 = x0 + TB < SC_W ? x0 + TB : SC_W, y1 = y0 + TB < SC_H ? y0 + TB : SC_H;
            int r = corner[by * (nbx + 1) + bx];
            if (r >= 0 && corner[by * (nbx + 1) + bx + 1] == r && corner[(by + 1) * (nbx + 1) + bx] == r &&
                corner[(by + 1) * (nbx + 1) + bx + 1] == r) {
                float v = (float)region_luminance(r);
                for (int y = y0; y < y1; y++)
                    for (int x = x0; x < x1; x++) L[(size_t)y * SC_W + x] = v;
                continue;
            }
            int w = x1 - x0 + 1;
            for (int y = y0; y <= y1; y++)
                for (int x = x0; x <= x1; x++) pc[(y - y0) * w + (x - x0)] = region_at(&pose, s->p, x - 0.5, y - 0.5);
            for (int y = y0; y < y1; y++)
                for (int x = x0; x < x1; x++) {
                    const int *c = &pc[(y - y0) * w + (x - x0)];
                    double v;
                    if (c[0] >= 0 && c[1] == c[0] && c[w] == c[0] && c[w + 1] == c[0]) {
                        v = region_luminance(c[0]);
                    } else {
                        /* stratified: one sample jittered within each of the 4 x 4 sub-cells, so
                         * that edges along the pixel rows are not quantised to 1/4 px (a regular
                         * grid biases the corners by up to 0.1 px in near-frontal views) */
                        double sum = 0.0;
                        for (int sy = 0; sy < 4; sy++)
                            for (int sx = 0; sx < 4; sx++) {
                                uint64_t hsh = jitter_hash((uint64_t)y * SC_W + (uint64_t)x, (uint64_t)(sy * 4 + sx), A, B);
                                double jx = (double)(hsh & 0xffffffffu) / 4294967296.0;
                                double jy = (double)(hsh >> 32) / 4294967296.0;
                                sum += region_luminance(region_at(&pose, s->p, x - 0.5 + 0.25 * (sx + jx), y - 0.5 + 0.25 * (sy + jy)));
                            }
                        v = sum / 16.0;
                    }
                    L[(size_t)y * SC_W + x] = (float)v;
                }
        }
    }
}

/* Raw counts of a w x h window at (x0, y0) of luminance L (NULL: uniform `Lu`). */
static void expose(const sensor *s, uint64_t seed, int kind, uint64_t image, const int roi[4],
                   const float *L, double Lu, double t, double gain, float *raw) {
    for (int j = 0; j < roi[3]; j++) {
        int y = roi[1] + j;
        grng g;
        grng_init(&g, seed, stream_id(kind, image, (uint64_t)y));
        for (int i = 0; i < roi[2]; i++) {
            int x = roi[0] + i;
            size_t idx = (size_t)y * SC_W + x;
            double lum = L ? L[(size_t)j * roi[2] + i] : Lu;
            double sig = s->p[CLS_RIG_PHOT_SCALE] * s->vig[idx] * lum * t * gain;
            raw[(size_t)j * roi[2] + i] = adc(&g, s, idx, sig, t, gain);
        }
    }
}

/* ---------------------------------------------------------------- writing */

typedef struct dark_entry { double t, gain; char rel[64]; } dark_entry;

typedef struct job {
    cls_ctx *ctx;
    const cls_lamp *lamp;
    cls_synth_camera_opts o;
    char *final_dir;  /* without trailing slashes */
    char *tmp;        /* the temporary set directory */
    sensor s;
    progress pr;
    size_t n_dark;
    dark_entry dark[16];
} job;

/* The dark file for (t, gain), registered once under the name `name` of its first use. */
static const char *dark_for(job *J, double t, double gain, const char *name) {
    for (size_t i = 0; i < J->n_dark; i++)
        if (J->dark[i].t == t && J->dark[i].gain == gain) return J->dark[i].rel;
    if (J->n_dark >= sizeof J->dark / sizeof J->dark[0]) return NULL;
    dark_entry *d = &J->dark[J->n_dark];
    d->t = t;
    d->gain = gain;
    snprintf(d->rel, sizeof d->rel, "dark/%s.exr", name);
    J->n_dark++;
    return d->rel;
}

/* Writes a raw image through a thread's own context; the first failure is kept in `first`. */
static cls_status write_image(cls_ctx *tctx, const char *dir, const char *rel, int w, int h, float *data) {
    char *path = path_join(dir, rel);
    if (!path) return cls_error(tctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_image im = {w, h, data};
    cls_status st = cls_raw_write(tctx, path, &im);
    free(path);
    return st;
}

/* The dark frames: for each (t, gain), the mean of SC_NDARK dark exposures of the sensor. */
static cls_status write_darks(job *J) {
    float *img = malloc((size_t)SC_W * SC_H * sizeof(float));
    if (!img) return cls_error(J->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a dark frame");
    cls_status st = CLS_OK;
    for (size_t d = 0; d < J->n_dark && !st; d++) {
        double t = J->dark[d].t;
#pragma omp parallel for schedule(static)
        for (int y = 0; y < SC_H; y++) {
            grng g;
            grng_init(&g, J->o.seed, stream_id(ST_DARK, d, (uint64_t)y));
            for (int x = 0; x < SC_W; x++) {
                size_t idx = (size_t)y * SC_W + x;
                double sum = 0.0;
                for (int k = 0; k < SC_NDARK; k++) sum += adc(&g, &J->s, idx, 0.0, t, J->dark[d].gain);
                img[idx] = (float)(sum / SC_NDARK);
            }
        }
        st = write_image(J->ctx, J->tmp, J->dark[d].rel, SC_W, SC_H, img);
        prog_step(&J->pr);
    }
    free(img);
    return st;
}

static cls_status check_pixels(job *J, size_t w, size_t h, const char *what) {
    size_t n;
    if (!cls_size_mul(&n, w, h) || n > cls_ctx_limits(J->ctx)->max_image_pixels)
        return cls_error(J->ctx, CLS_ERR_LIMIT, NULL, 0,
                         "%s of %zu x %zu pixels is beyond the image limit of %zu pixels", what, w, h,
                         cls_ctx_limits(J->ctx)->max_image_pixels);
    return CLS_OK;
}

/* ---------------------------------------------------------------- truth */

static void draw_truth(job *J) {
    grng g;
    grng_init(&g, J->o.seed, stream_id(ST_TRUTH, 0, 0));
    cls_rig rig;
    cls_rig_nominal(&rig, SC_W, SC_H, SC_F_PX, J->o.distance_m);
    double *p = J->s.p;
    memcpy(p, rig.p, sizeof rig.p);
    double fx = SC_F_PX * (1.0 + 0.01 * gauss(&g));
    p[CLS_RIG_FX] = fx;
    p[CLS_RIG_FY] = fx * (1.0 + 0.002 * gauss(&g));
    p[CLS_RIG_CX] = 0.5 * (SC_W - 1) + 4.0 * gauss(&g);
    p[CLS_RIG_CY] = 0.5 * (SC_H - 1) + 4.0 * gauss(&g);
    p[CLS_RIG_K1] = -0.15 + 0.02 * gauss(&g);
    p[CLS_RIG_K2] = 0.08 + 0.02 * gauss(&g);
    p[CLS_RIG_P1] = 5e-4 * gauss(&g);
    p[CLS_RIG_P2] = 5e-4 * gauss(&g);
    for (int k = 0; k < 3; k++) p[CLS_RIG_CAM_RX + k] += 0.5 * DEG * gauss(&g);
    for (int k = 0; k < 3; k++) p[CLS_RIG_CAM_TX + k] += 0.003 * gauss(&g);
    p[CLS_RIG_INNER_TILT] = 0.3 * DEG * gauss(&g);
    p[CLS_RIG_INNER_OFFSET] = 0.0015 * gauss(&g);
    p[CLS_RIG_INNER_ZERO] = 0.3 * DEG * gauss(&g);
    for (int k = 0; k < 3; k++) p[CLS_RIG_LAMP_X + k] = 0.002 * gauss(&g);
    p[CLS_RIG_PHOT_SCALE] = 40.0 * (1.0 + 0.05 * gauss(&g));
    p[CLS_RIG_VIG1] = -0.25 + 0.03 * gauss(&g);
    p[CLS_RIG_VIG2] = 0.05 + 0.02 * gauss(&g);
    J->s.ref_true = SC_REF_CD * (1.0 + SC_REF_REL * gauss(&g));
}

static void make_sensor_maps(job *J) {
#pragma omp parallel for schedule(static)
    for (int y = 0; y < SC_H; y++) {
        grng g;
        grng_init(&g, J->o.seed, stream_id(ST_DSNU, 0, (uint64_t)y));
        for (int x = 0; x < SC_W; x++) {
            size_t idx = (size_t)y * SC_W + x;
            J->s.dsnu[idx] = (float)(SC_DSNU_DN * gauss(&g));
            J->s.vig[idx] = (float)cls_cam_vignetting(J->s.p, x, y);
            static const double off[2] = {-0.25, 0.25};
            for (int q = 0; q < 4; q++) {
                cls_vec3 d;
                if (!cls_cam_unproject(J->s.p, x + off[q % 2], y + off[q / 2], &d)) d = cls_v3(NAN, 0, 0);
                J->s.sub[4 * idx + q] = d;
            }
        }
    }
}

static cls_status write_truth(job *J, size_t n_frames, size_t n_cap, size_t n_survey, const double *lamp_t, int n_exp,
                              double t_target, double t_flat) {
    json_object *root = json_object_new_object();
    if (!root) return cls_error(J->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    json_object_object_add(root, "format", json_object_new_string("cls-truth"));
    json_object_object_add(root, "version", json_object_new_int(1));
    json_object_object_add(root, "lamp", json_object_new_string(cls_lamp_name(J->lamp)));
    json_object_object_add(root, "seed", json_object_new_int64((int64_t)J->o.seed));
    json_object *par = json_object_new_object();
    for (int i = 0; i < CLS_RIG_COUNT; i++)
        json_object_object_add(par, cls_rig_param_name(i), json_object_new_double(J->s.p[i]));
    json_object_object_add(root, "parameters", par);
    json_object_object_add(root, "reference_luminance_true_cd_m2", json_object_new_double(J->s.ref_true));
    json_object *sen = json_object_new_object();
    json_object_object_add(sen, "width_px", json_object_new_int(SC_W));
    json_object_object_add(sen, "height_px", json_object_new_int(SC_H));
    json_object_object_add(sen, "bit_depth", json_object_new_int(SC_BITS));
    json_object_object_add(sen, "saturation_dn", json_object_new_double(SC_SAT));
    json_object_object_add(sen, "conversion_gain_e_per_dn", json_object_new_double(SC_KE));
    json_object_object_add(sen, "read_noise_dn", json_object_new_double(SC_READ_DN));
    json_object_object_add(sen, "black_level_dn", json_object_new_double(SC_BLACK_DN));
    json_object_object_add(sen, "dsnu_rms_dn", json_object_new_double(SC_DSNU_DN));
    json_object_object_add(sen, "dark_current_dn_per_s", json_object_new_double(SC_DARK_DN_S));
    json_object_object_add(sen, "dark_frames_averaged", json_object_new_int(SC_NDARK));
    json_object_object_add(sen, "poisson_normal_above_e", json_object_new_double(30.0));
    json_object_object_add(root, "sensor", sen);
    json_object *smp = json_object_new_object();
    json_object_object_add(smp, "cap_step_deg", json_object_new_double(J->o.cap_step_deg));
    json_object_object_add(smp, "cap_half_angle_deg", json_object_new_double(SC_CAP_DEG));
    json_object_object_add(smp, "sphere_step_deg", json_object_new_double(J->o.sphere_step_deg));
    json_object_object_add(smp, "survey_step_deg", json_object_new_double(J->o.survey_step_deg));
    json_object_object_add(smp, "frames", json_object_new_int64((int64_t)n_frames));
    json_object_object_add(smp, "survey_frames", json_object_new_int64((int64_t)n_survey));
    json_object_object_add(smp, "cap_frames", json_object_new_int64((int64_t)n_cap));
    json_object_object_add(smp, "sphere_frames", json_object_new_int64((int64_t)(n_frames - n_cap - n_survey)));
    json_object_object_add(smp, "target_frames", json_object_new_int(J->o.n_target));
    json_object_object_add(smp, "lamp_subpixel_samples", json_object_new_int(4));
    json_object_object_add(smp, "target_subpixel_samples", json_object_new_int(16));
    json_object_object_add(root, "sampling", smp);
    json_object *ex = json_object_new_object();
    json_object *la = json_object_new_array();
    for (int e = 0; e < n_exp; e++) json_object_array_add(la, json_object_new_double(lamp_t[e]));
    json_object_object_add(ex, "lamp_s", la);
    json_object_object_add(ex, "target_s", json_object_new_double(t_target));
    json_object_object_add(ex, "flat_s", json_object_new_double(t_flat));
    json_object_object_add(root, "exposures", ex);
    char *path = path_join(J->tmp, "truth.json");
    cls_status st = CLS_OK;
    if (!path) st = cls_error(J->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    else if (json_object_to_file_ext(path, root, JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_NOSLASHESCAPE) != 0)
        st = cls_error(J->ctx, CLS_ERR_IO, path, 0, "cannot write the truth file: %s", strerror(errno));
    free(path);
    json_object_put(root);
    return st;
}

/* ---------------------------------------------------------------- the manifest */

/* Paths in the set as cls_mset_write takes them: below the set directory. */
static char *set_path(job *J, const char *rel) { return path_join(J->tmp, rel); }

static void mset_release(cls_mset *m) {
    /* frees what run() allocated into the on-stack set */
    for (size_t i = 0; i < m->n_frames; i++) {
        for (size_t e = 0; e < m->frames[i].n_exposures; e++) {
            free(m->frames[i].exposures[e].file);
            free(m->frames[i].exposures[e].dark);
        }
        free(m->frames[i].exposures);
    }
    free(m->frames);
    for (size_t i = 0; i < m->n_target_frames; i++) {
        free(m->target_frames[i].image.file);
        free(m->target_frames[i].image.dark);
    }
    free(m->target_frames);
    for (size_t i = 0; i < m->n_flat; i++) {
        free(m->flat[i].file);
        free(m->flat[i].dark);
    }
    free(m->flat);
    free(m->name);
    free(m->dir);
    free(m->manifest_path);
    free(m->gonio_type);
    free(m->camera_model);
    free(m->lamp_description);
    memset(m, 0, sizeof *m);
}

static int fill_exposure(job *J, cls_mset_exposure *x, const char *rel, double t, double gain, const char *dark_name) {
    const char *drel = dark_for(J, t, gain, dark_name);
    x->exposure_s = t;
    x->gain = gain;
    x->file = set_path(J, rel);
    x->dark = drel ? set_path(J, drel) : NULL;
    return x->file && x->dark;
}

/* ---------------------------------------------------------------- the run */

/* Angles, sensor window and luminance buffer of frames [i0, i1). */
static cls_status prepare_frames(job *J, lamp_frame *fr, const cls_vec3 *dirs, size_t i0, size_t i1, cls_vec3 bc, double rad) {
    cls_status st = CLS_OK;
    for (size_t i = i0; i < i1 && !st; i++) {
        cls_gonio_angles_for_direction(dirs[i], &fr[i].A, &fr[i].B);
        if (!sphere_roi(J->s.p, fr[i].A, fr[i].B, bc, rad, fr[i].roi))
            st = cls_error(J->ctx, CLS_ERR_USAGE, NULL, 0,
                           "the lamp lies outside the camera's view at frame %zu (A %.3f, B %.3f deg) — use a larger distance",
                           i + 1, fr[i].A, fr[i].B);
        else if (!(st = check_pixels(J, (size_t)fr[i].roi[2], (size_t)fr[i].roi[3], "a lamp frame window")) &&
                 !(fr[i].L = malloc((size_t)fr[i].roi[2] * fr[i].roi[3] * sizeof(float))))
            st = cls_error(J->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for lamp frame %zu", i + 1);
    }
    return st;
}

/* The lamp frames: a survey of the whole sphere, then the dense plan where it saw light, each
 * frame's window rendered (fr[i].L); *vlmax the brightest luminance any frame saw. On failure
 * the caller frees *fr_out and *dirs_out as on success (n_out frames). */
static cls_status lamp_frames(job *J, cls_box box, lamp_frame **fr_out, cls_vec3 **dirs_out, size_t *n_out, size_t *n_survey_out,
                              size_t *n_cap_out, double *vlmax_out) {
    cls_ctx *ctx = J->ctx;
    const cls_lamp *lamp = J->lamp;
    cls_status st = CLS_OK;
    lamp_frame *fr = NULL;
    cls_vec3 *dirs = NULL;
    size_t n = 0, n_cap = 0, n_survey = 0;
    /* lamp frames, pass 1: the survey of the whole sphere */
    cls_vec3 bc = cls_v3_scale(cls_v3_add(box.min, box.max), 0.5);
    double rad = 0.5 * sqrt(3.0) * 1.02 * cls_box_size(box);
    dirs = make_survey(J->o.survey_step_deg, &n_survey);
    if (!dirs) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the frame directions"); goto fail; }
    fr = calloc(n_survey, sizeof *fr);
    if (!fr) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the frames"); goto fail; }
    n = n_survey;
    if ((st = prepare_frames(J, fr, dirs, 0, n, bc, rad))) goto fail;
    prog_phase(&J->pr, 0.0, 0.10, n);
#pragma omp parallel for schedule(dynamic, 1)
    for (size_t i = 0; i < n; i++) {
        render_lamp_frame(lamp, &J->s, &fr[i]);
        prog_step(&J->pr);
    }
    /* pass 2: the dense plan where the survey saw light */
    {
        cls_vec3 *lit = malloc(n_survey * sizeof *lit);
        if (!lit) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto fail; }
        size_t n_lit = 0;
        for (size_t i = 0; i < n_survey; i++)
            if (fr[i].vlmax > 0.0) lit[n_lit++] = dirs[i];
        size_t n_dense = 0;
        cls_vec3 *dd = make_dense(J->o.cap_step_deg, J->o.sphere_step_deg, J->o.survey_step_deg, lit, n_lit, &n_dense, &n_cap);
        free(lit);
        if (!dd) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the frame directions"); goto fail; }
        if (n_survey + n_dense > SC_MAX_FRAMES) {
            free(dd);
            st = cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "%zu lamp frames is more than %d — choose larger cap and sphere steps",
                           n_survey + n_dense, SC_MAX_FRAMES);
            goto fail;
        }
        cls_vec3 *all = realloc(dirs, (n_survey + n_dense) * sizeof *all);
        lamp_frame *fr2 = all ? realloc(fr, (n_survey + n_dense) * sizeof *fr2) : NULL;
        if (all) dirs = all;
        if (fr2) fr = fr2;
        if (!all || !fr2) { free(dd); st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the frames"); goto fail; }
        memcpy(dirs + n_survey, dd, n_dense * sizeof *dd);
        memset(fr + n_survey, 0, n_dense * sizeof *fr);
        free(dd);
        n = n_survey + n_dense;
    }
    if ((st = prepare_frames(J, fr, dirs, n_survey, n, bc, rad))) goto fail;
    {
        size_t total = 0;
        for (size_t i = 0; i < n; i++) total += (size_t)fr[i].roi[2] * fr[i].roi[3];
        if (total > ((size_t)1 << 29)) {
            st = cls_error(ctx, CLS_ERR_LIMIT, NULL, 0,
                           "%zu lamp frames hold %zu pixels, more than the simulator keeps in memory (2^29) — choose "
                           "larger cap and sphere steps", n, total);
            goto fail;
        }
    }
    prog_phase(&J->pr, 0.10, 0.60, n - n_survey);
#pragma omp parallel for schedule(dynamic, 1)
    for (size_t i = n_survey; i < n; i++) {
        render_lamp_frame(lamp, &J->s, &fr[i]);
        prog_step(&J->pr);
    }
    double vlmax = 0.0;
    for (size_t i = 0; i < n; i++) vlmax = fmax(vlmax, fr[i].vlmax);
    if (!(vlmax > 0.0)) {
        st = cls_error(ctx, CLS_ERR_INPUT, NULL, 0, "the lamp '%s' shows no light in any frame", cls_lamp_name(lamp));
        goto fail;
    }
    *vlmax_out = vlmax;
fail:
    *fr_out = fr;
    *dirs_out = dirs;
    *n_out = n;
    *n_survey_out = n_survey;
    *n_cap_out = n_cap;
    return st;
}

/* The manifest's lamp frames: angles, windows and the exposure bracket (registers the darks). */
static cls_status manifest_lamp_frames(job *J, cls_mset *set, const lamp_frame *fr, size_t n, const double *lamp_t, int ne) {
    cls_ctx *ctx = J->ctx;
    cls_status st = CLS_OK;
    /* the manifest's lamp frames (registers the darks) */
    set->n_frames = n;
    set->frames = calloc(n, sizeof *set->frames);
    if (!set->frames) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    for (size_t i = 0; i < n && !st; i++) {
        cls_mset_frame *m = &set->frames[i];
        m->outer_deg = fr[i].A;
        m->inner_deg = fr[i].B;
        memcpy(m->roi, fr[i].roi, sizeof m->roi);
        m->exposures = calloc((size_t)ne, sizeof *m->exposures);
        if (!m->exposures) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); break; }
        m->n_exposures = (size_t)ne;
        for (int e = 0; e < ne; e++) {
            char rel[64];
            snprintf(rel, sizeof rel, "lamp/f%04zu_e%d.png", i + 1, e);
            char dn[24]; /* "lamp_e" and any int */
            snprintf(dn, sizeof dn, "lamp_e%d", e);
            if (!fill_exposure(J, &m->exposures[e], rel, lamp_t[e], 1.0, dn)) {
                st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
                break;
            }
        }
    }
    return st;
}

/* The lamp frames' counts, exposed and written in parallel (each thread with its own context);
 * each frame's rendered window is freed once written. */
static cls_status write_lamp_frames(job *J, cls_ctx **tctx, lamp_frame *fr, size_t n, const double *lamp_t, int ne) {
    cls_ctx *ctx = J->ctx;
    /* lamp frames: counts, written in parallel (each thread with its own context) */
    prog_phase(&J->pr, 0.70, 0.18, n);
    {
        int pst = CLS_OK;
        const char *pmsg = NULL;
#pragma omp parallel
        {
            cls_ctx *tc = tctx[thread_num()];
            float *raw = NULL;
            size_t cap = 0;
#pragma omp for schedule(dynamic, 1)
            for (size_t i = 0; i < n; i++) {
                int fst;
#pragma omp atomic read
                fst = pst;
                if (fst) continue;
                size_t np = (size_t)fr[i].roi[2] * fr[i].roi[3];
                if (np > cap) {
                    free(raw);
                    raw = malloc(np * sizeof(float));
                    cap = raw ? np : 0;
                }
                cls_status s1 = CLS_OK;
                if (!raw) s1 = cls_error(tc, CLS_ERR_NOMEM, NULL, 0, "out of memory");
                for (int e = 0; e < ne && !s1; e++) {
                    expose(&J->s, J->o.seed, ST_LAMP, (uint64_t)i * SC_MAX_EXPOSURES + e, fr[i].roi, fr[i].L, 0.0,
                           lamp_t[e], 1.0, raw);
                    char rel[64];
                    snprintf(rel, sizeof rel, "lamp/f%04zu_e%d.png", i + 1, e);
                    s1 = write_image(tc, J->tmp, rel, fr[i].roi[2], fr[i].roi[3], raw);
                }
                if (s1) {
#pragma omp critical(sc_err)
                    if (!pst) {
                        pmsg = cls_ctx_message(tc);
#pragma omp atomic write
                        pst = (int)s1;
                    }
                }
                free(fr[i].L);
                fr[i].L = NULL;
                prog_step(&J->pr);
            }
            free(raw);
        }
        if (pst) return cls_error(ctx, (cls_status)pst, NULL, 0, "%s", pmsg ? pmsg : "writing a lamp frame failed");
    }
    return CLS_OK;
}

/* The target frames (full sensor, one exposure each) and the flat field (the luminance
 * standard over the whole sensor), into the manifest and the folder. */
static cls_status target_and_flat(job *J, cls_mset *set, double t_target, double t_flat) {
    cls_ctx *ctx = J->ctx;
    cls_status st = CLS_OK;
    /* target frames: full sensor, one exposure */
    size_t nt = (size_t)J->o.n_target;
    float *img = malloc((size_t)SC_W * SC_H * sizeof(float));
    float *raw = malloc((size_t)SC_W * SC_H * sizeof(float));
    int *corner = malloc((size_t)((SC_W + TB - 1) / TB + 1) * ((SC_H + TB - 1) / TB + 1) * sizeof(int));
    if (!img || !raw || !corner) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    set->target_frames = calloc(nt, sizeof *set->target_frames);
    if (!set->target_frames) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    set->n_target_frames = nt;
    prog_phase(&J->pr, 0.88, 0.08, nt);
    for (size_t k = 0; k < nt && !st; k++) {
        cls_mset_target_frame *tf = &set->target_frames[k];
        cls_gonio_angles_for_direction(target_direction(k, nt), &tf->outer_deg, &tf->inner_deg);
        char rel[64];
        snprintf(rel, sizeof rel, "target/t%03zu.png", k + 1);
        if (!fill_exposure(J, &tf->image, rel, t_target, 1.0, "target")) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); break; }
        render_target(&J->s, tf->outer_deg, tf->inner_deg, corner, img);
#pragma omp parallel for schedule(static)
        for (int y = 0; y < SC_H; y++) {
            int row[4] = {0, y, SC_W, 1};
            expose(&J->s, J->o.seed, ST_TARGET, k, row, img + (size_t)y * SC_W, 0.0, t_target, 1.0, raw + (size_t)y * SC_W);
        }
        st = write_image(ctx, J->tmp, rel, SC_W, SC_H, raw);
        prog_step(&J->pr);
    }

    /* flat field: the luminance standard over the whole sensor */
    if (!st) {
        set->flat = calloc(SC_NFLAT, sizeof *set->flat);
        if (!set->flat) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        else set->n_flat = SC_NFLAT;
    }
    prog_phase(&J->pr, 0.96, 0.02, SC_NFLAT);
    for (size_t k = 0; k < SC_NFLAT && !st; k++) {
        char rel[64];
        snprintf(rel, sizeof rel, "flat/flat%02zu.png", k + 1);
        if (!fill_exposure(J, &set->flat[k], rel, t_flat, 1.0, "flat")) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); break; }
#pragma omp parallel for schedule(static)
        for (int y = 0; y < SC_H; y++) {
            int row[4] = {0, y, SC_W, 1};
            expose(&J->s, J->o.seed, ST_FLAT, k, row, NULL, J->s.ref_true, t_flat, 1.0, raw + (size_t)y * SC_W);
        }
        st = write_image(ctx, J->tmp, rel, SC_W, SC_H, raw);
        prog_step(&J->pr);
    }
done:
    free(raw);
    free(img);
    free(corner);
    return st;
}

/* The manifest's fixed part: names, the goniometer, the camera's nominal data, the target
 * and the luminance standard. */
static cls_status manifest_fields(job *J, cls_mset *set, cls_box box) {
    const cls_lamp *lamp = J->lamp;
    set->dir = strdup(J->tmp);
    set->manifest_path = path_join(J->tmp, "manifest.json");
    char name[128];
    snprintf(name, sizeof name, "synthetic %s, seed %llu", cls_lamp_name(lamp), (unsigned long long)J->o.seed);
    set->name = strdup(name);
    set->gonio_type = strdup("lamp-rotating-two-axis");
    set->camera_model = strdup("cls synthetic 640x480 12-bit monochrome");
    set->lamp_description = strdup(cls_lamp_description(lamp) ? cls_lamp_description(lamp) : cls_lamp_name(lamp));
    if (!set->dir || !set->manifest_path || !set->name || !set->gonio_type || !set->camera_model || !set->lamp_description)
        return cls_error(J->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    set->outer_range_deg[0] = -90.0;
    set->outer_range_deg[1] = 90.0;
    set->inner_range_deg[0] = -180.0;
    set->inner_range_deg[1] = 180.0;
    set->nominal_distance_m = J->o.distance_m;
    set->width = SC_W;
    set->height = SC_H;
    set->pixel_pitch_m = SC_PITCH_M;
    set->focal_length_m = SC_FOCAL_M;
    set->bit_depth = SC_BITS;
    set->saturation_dn = SC_SAT;
    set->conversion_gain_e_per_dn = SC_KE;
    set->read_noise_dn = SC_READ_DN;
    set->dark_frames_averaged = SC_NDARK;
    set->lamp_envelope = box;
    set->quantity = cls_lamp_quantity(lamp);
    set->target_cols = SC_TGT_COLS;
    set->target_rows = SC_TGT_ROWS;
    set->target_square_m = SC_TGT_SQ;
    memset(set->target_R, 0, sizeof set->target_R);
    set->target_R[0] = set->target_R[4] = set->target_R[8] = 1.0;
    memcpy(set->target_t, tgt_t, sizeof set->target_t);
    set->reference_luminance = SC_REF_CD;
    set->reference_rel_uncertainty = SC_REF_REL;
    return CLS_OK;
}

static cls_status run(job *J) {
    cls_ctx *ctx = J->ctx;
    const cls_lamp *lamp = J->lamp;
    cls_status st = CLS_OK;
    cls_mset set;
    memset(&set, 0, sizeof set);
    lamp_frame *fr = NULL;
    cls_vec3 *dirs = NULL;
    size_t n = 0, n_cap = 0, n_survey = 0;
    cls_ctx **tctx = NULL;
    int nthreads = threads_max();

    J->s.dsnu = malloc((size_t)SC_W * SC_H * sizeof(float));
    J->s.vig = malloc((size_t)SC_W * SC_H * sizeof(float));
    J->s.sub = malloc((size_t)4 * SC_W * SC_H * sizeof(cls_vec3));
    if (!J->s.dsnu || !J->s.vig || !J->s.sub) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the sensor maps");
    draw_truth(J);
    make_sensor_maps(J);

    tctx = calloc((size_t)nthreads, sizeof *tctx);
    if (!tctx) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    for (int k = 0; k < nthreads; k++) {
        if (cls_ctx_create(&tctx[k]) != CLS_OK) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
        *cls_ctx_limits(tctx[k]) = *cls_ctx_limits(ctx); /* cls_raw_write checks the caller's limits */
    }

    cls_box box = cls_lamp_box(lamp);
    double vlmax = 0;
    if ((st = lamp_frames(J, box, &fr, &dirs, &n, &n_survey, &n_cap, &vlmax))) goto done;

    /* exposures: the brightest pixel at SC_LAMP_FILL of full scale in the shortest */
    double S = J->s.p[CLS_RIG_PHOT_SCALE];
    int ne = J->o.n_exposures;
    double lamp_t[SC_MAX_EXPOSURES];
    lamp_t[0] = (SC_LAMP_FILL * SC_SAT - SC_BLACK_DN) / (S * vlmax);
    for (int e = 1; e < ne; e++) lamp_t[e] = lamp_t[e - 1] * SC_RATIO;
    double t_target = (SC_TARGET_FILL * SC_SAT - SC_BLACK_DN) / (S * SC_TGT_WHITE);
    double t_flat = (SC_FLAT_FILL * SC_SAT - SC_BLACK_DN) / (S * J->s.ref_true);

    if ((st = manifest_lamp_frames(J, &set, fr, n, lamp_t, ne))) goto done;
    if ((st = write_lamp_frames(J, tctx, fr, n, lamp_t, ne))) goto done;
    if ((st = target_and_flat(J, &set, t_target, t_flat))) goto done;

    /* dark frames */
    prog_phase(&J->pr, 0.98, 0.02, J->n_dark);
    if ((st = write_darks(J))) goto done;

    /* manifest and truth */
    if ((st = manifest_fields(J, &set, box))) goto done;
    if ((st = cls_mset_write(ctx, J->tmp, &set))) goto done;
    st = write_truth(J, n, n_cap, n_survey, lamp_t, ne, t_target, t_flat);

done:
    if (fr)
        for (size_t i = 0; i < n; i++) free(fr[i].L);
    free(fr);
    free(dirs);
    if (tctx)
        for (int k = 0; k < nthreads; k++) cls_ctx_free(tctx[k]);
    free(tctx);
    mset_release(&set);
    return st;
}

cls_status cls_synth_camera(cls_ctx *ctx, const char *dir, const cls_lamp *lamp, const cls_synth_camera_opts *opts) {
    if (!lamp || !dir || !*dir)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_synth_camera: lamp and output directory are required");
    job J;
    memset(&J, 0, sizeof J);
    J.ctx = ctx;
    J.lamp = lamp;
    /* taken as given (cls_synth_camera_opts_default is the only default) and checked below */
    if (opts) J.o = *opts;
    else cls_synth_camera_opts_default(&J.o);
    if (J.o.seed == 0) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "seed 0: give a seed >= 1");
    if (!(J.o.survey_step_deg > 0)) J.o.survey_step_deg = fmax(10.0, J.o.sphere_step_deg);
    J.pr.o = &J.o;
    J.pr.last = -1.0;
    if (!(J.o.cap_step_deg >= 0.25 && J.o.cap_step_deg <= SC_CAP_DEG))
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cap step %g deg is outside 0.25 .. %g deg", J.o.cap_step_deg, SC_CAP_DEG);
    if (!(J.o.sphere_step_deg >= 0.5 && J.o.sphere_step_deg <= 90.0))
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "sphere step %g deg is outside 0.5 .. 90 deg", J.o.sphere_step_deg);
    if (!(J.o.survey_step_deg >= J.o.sphere_step_deg && J.o.survey_step_deg <= 90.0))
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "survey step %g deg must lie between the sphere step (%g deg) and 90 deg",
                         J.o.survey_step_deg, J.o.sphere_step_deg);
    if (J.o.n_target < 0 || J.o.n_target > 1000)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "%d target poses: 0 .. 1000 are supported", J.o.n_target);
    if (J.o.n_exposures < 3 || J.o.n_exposures > SC_MAX_EXPOSURES)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "%d exposures per position: 3 .. %d are supported",
                         J.o.n_exposures, SC_MAX_EXPOSURES);
    {
        cls_box b = cls_lamp_box(lamp);
        double rad = 0.5 * sqrt(3.0) * 1.02 * cls_box_size(b);
        if (!(J.o.distance_m >= 3.0 * rad && J.o.distance_m <= 100.0))
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                             "camera distance %g m: must lie between 3 times the lamp's sphere radius (%.3g m) and 100 m",
                             J.o.distance_m, 3.0 * rad);
    }

    /* the target directory: absent or empty; never touched before the final rename */
    size_t len = strlen(dir);
    while (len > 1 && dir[len - 1] == '/') len--;
    J.final_dir = malloc(len + 1);
    if (!J.final_dir) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    memcpy(J.final_dir, dir, len);
    J.final_dir[len] = 0;
    struct stat sb;
    cls_status st = CLS_OK;
    if (stat(J.final_dir, &sb) == 0) {
        if (!S_ISDIR(sb.st_mode))
            st = cls_error(ctx, CLS_ERR_USAGE, J.final_dir, 0, "exists and is not a directory — choose a new output directory");
        else if (!dir_is_empty(J.final_dir))
            st = cls_error(ctx, CLS_ERR_USAGE, J.final_dir, 0,
                           "exists and is not empty — choose a new output directory or remove this one");
    } else if (errno != ENOENT) {
        st = cls_error(ctx, CLS_ERR_IO, J.final_dir, 0, "cannot check the output directory: %s", strerror(errno));
    }
    if (st) { free(J.final_dir); return st; }
    /* the set is made in `SETDIR.<6 hex>.tmp` beside it (cls's one temporary naming scheme,
     * core/outfile.c) and renamed into place whole */
    J.tmp = cls_temp_path(J.final_dir, make_dir, NULL);
    if (!J.tmp) {
        st = cls_error(ctx, errno == ENOMEM ? CLS_ERR_NOMEM : CLS_ERR_IO, J.final_dir, 0,
                       "cannot create a directory beside it: %s — does the parent exist?", strerror(errno));
        free(J.final_dir);
        return st;
    }
    static const char *const subs[] = {"lamp", "target", "flat", "dark"};
    for (size_t i = 0; i < 4 && !st; i++) {
        char *p = path_join(J.tmp, subs[i]);
        if (!p) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        else if (mkdir(p, 0755) != 0) st = cls_error(ctx, CLS_ERR_IO, p, 0, "cannot create: %s", strerror(errno));
        free(p);
    }
    if (!st) st = run(&J);
    if (!st && rename(J.tmp, J.final_dir) != 0)
        st = cls_error(ctx, CLS_ERR_IO, J.final_dir, 0, "cannot move the finished set into place: %s", strerror(errno));
    if (st) cls_remove_tree(J.tmp);
    else if (J.o.progress_fn) J.o.progress_fn(J.o.progress_user, 1.0);
    if (!st && opts && opts->truth_out) {
        memset(opts->truth_out, 0, sizeof *opts->truth_out);
        memcpy(opts->truth_out->p, J.s.p, sizeof opts->truth_out->p);
        opts->truth_out->width = SC_W;
        opts->truth_out->height = SC_H;
    }
    free(J.s.dsnu);
    free(J.s.vig);
    free(J.s.sub);
    free(J.tmp);
    free(J.final_dir);
    return st;
}
