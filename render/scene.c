/* scene.c — scene files (docs/SCENE.md): parser, ray-quad intersection, camera rays and the
 * light poses. Shared by cpu.c and gl.c through internal_render.h. */
#include "internal_render.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* ---------------------------------------------------------------- frames */

cls_vec3 cls_light_to_world_dir(const cls_scene_light *l, cls_vec3 d) {
    return cls_v3(l->R[0][0] * d.x + l->R[0][1] * d.y + l->R[0][2] * d.z,
                  l->R[1][0] * d.x + l->R[1][1] * d.y + l->R[1][2] * d.z,
                  l->R[2][0] * d.x + l->R[2][1] * d.y + l->R[2][2] * d.z);
}
cls_vec3 cls_light_to_world_point(const cls_scene_light *l, cls_vec3 p) {
    return cls_v3_add(cls_light_to_world_dir(l, p), l->t);
}
/* R is a rotation: its inverse is its transpose. */
cls_vec3 cls_world_to_light_dir(const cls_scene_light *l, cls_vec3 d) {
    return cls_v3(l->R[0][0] * d.x + l->R[1][0] * d.y + l->R[2][0] * d.z,
                  l->R[0][1] * d.x + l->R[1][1] * d.y + l->R[2][1] * d.z,
                  l->R[0][2] * d.x + l->R[1][2] * d.y + l->R[2][2] * d.z);
}
cls_vec3 cls_world_to_light_point(const cls_scene_light *l, cls_vec3 p) {
    return cls_world_to_light_dir(l, cls_v3_sub(p, l->t));
}

/* ---------------------------------------------------------------- queries */

void cls_scene_resolution(const cls_scene *s, int *w, int *h) {
    if (w) *w = s ? s->cam.width : 0;
    if (h) *h = s ? s->cam.height : 0;
}

/* Parallelogram hit: solve o + t d = origin + a e1 + b e2 by Cramer's rule with the scalar
 * triple products (Moeller-Trumbore); a, b in [0,1] with a tiny tolerance so that rays
 * through a shared edge of two faces of a box hit one of them. */
static int quad_hit(const cls_quad *q, cls_vec3 o, cls_vec3 d, double *t) {
    cls_vec3 pv = cls_v3_cross(d, q->e2);
    double det = cls_v3_dot(q->e1, pv);
    if (det == 0.0 || !isfinite(det)) return 0;
    double inv = 1.0 / det;
    cls_vec3 tv = cls_v3_sub(o, q->origin);
    double a = cls_v3_dot(tv, pv) * inv;
    const double eps = 1e-12;
    if (a < -eps || a > 1 + eps) return 0;
    cls_vec3 qv = cls_v3_cross(tv, q->e1);
    double b = cls_v3_dot(d, qv) * inv;
    if (b < -eps || b > 1 + eps) return 0;
    *t = cls_v3_dot(q->e2, qv) * inv;
    return isfinite(*t);
}

int cls_scene_hit(const cls_scene *s, cls_vec3 o, cls_vec3 d, double tmin, double tmax, double *t) {
    int best = -1;
    double bt = tmax;
    for (int i = 0; i < s->nquads; i++) {
        double ti;
        if (quad_hit(&s->quads[i], o, d, &ti) && ti > tmin && ti < bt) { bt = ti; best = i; }
    }
    if (best >= 0 && t) *t = bt;
    return best;
}

/* Camera basis: forward f, right r, true up u (right-handed, image x along r, y along -u). */
static void camera_basis(const cls_camera *c, cls_vec3 *f, cls_vec3 *r, cls_vec3 *u) {
    *f = cls_v3_norm(cls_v3_sub(c->look, c->eye));
    *r = cls_v3_norm(cls_v3_cross(*f, c->up));
    *u = cls_v3_cross(*r, *f);
}

void cls_scene_camera_ray(const cls_scene *s, int w, int h, double px, double py, cls_vec3 *o, cls_vec3 *d) {
    cls_vec3 f, r, u;
    camera_basis(&s->cam, &f, &r, &u);
    double th = tan(0.5 * s->cam.fov_deg * CLS_PI / 180.0);
    double aspect = (double)w / (double)h;
    double sx = (2.0 * (px + 0.5) / w - 1.0) * th * aspect;
    double sy = (1.0 - 2.0 * (py + 0.5) / h) * th;
    *o = s->cam.eye;
    *d = cls_v3_norm(cls_v3_add(f, cls_v3_add(cls_v3_scale(r, sx), cls_v3_scale(u, sy))));
}

/* ---------------------------------------------------------------- freeing */

void cls_scene_free(cls_scene *s) {
    if (!s) return;
    for (int i = 0; i < s->nlights; i++) {
        free(s->lights[i].spec);
        cls_lf_free(s->lights[i].lf);
        if (s->lights[i].em.free) s->lights[i].em.free(s->lights[i].em.self);
    }
    free(s->lights);
    free(s->quads);
    free(s->path);
    free(s);
}

/* ---------------------------------------------------------------- parser */

typedef struct parser {
    cls_ctx *ctx;
    const char *path;
    long line;
    char *cur;          /* next token position in the current line */
    const char *stmt;   /* statement keyword, for messages */
    cls_scene_opts opts;
} parser;

static char *next_token(parser *p) {
    char *s = p->cur;
    while (*s && isspace((unsigned char)*s)) s++;
    if (!*s) { p->cur = s; return NULL; }
    char *e = s;
    while (*e && !isspace((unsigned char)*e)) e++;
    if (*e) *e++ = '\0';
    p->cur = e;
    return s;
}

static cls_status perr(parser *p, const char *fmt, const char *a, const char *b) {
    char what[512];
    snprintf(what, sizeof what, fmt, a ? a : "", b ? b : "");
    return cls_error(p->ctx, CLS_ERR_INPUT, p->path, p->line, "%s", what);
}

/* A number; `length` accepts the suffixes mm, cm and m (bare numbers are metres). */
static cls_status parse_num(parser *p, const char *what, int length, double *out) {
    char *tok = next_token(p);
    if (!tok) return perr(p, "'%s' expects a number for %s here — the line ends early", p->stmt, what);
    errno = 0;
    char *end;
    double v = strtod(tok, &end);
    if (end == tok) return perr(p, "expected a number for %s, not '%s'", what, tok);
    double f = 1.0;
    if (*end && length) {
        if (!strcmp(end, "mm")) f = 1e-3;
        else if (!strcmp(end, "cm")) f = 1e-2;
        else if (!strcmp(end, "m")) f = 1.0;
        else return perr(p, "expected a length for %s, not '%s' (units: mm, cm, m)", what, tok);
    } else if (*end) return perr(p, "expected a number for %s, not '%s'", what, tok);
    v *= f;
    if (!isfinite(v)) return perr(p, "%s must be finite, not '%s'", what, tok);
    *out = v;
    return CLS_OK;
}

static cls_status parse_vec(parser *p, const char *what, int length, cls_vec3 *out) {
    cls_status st;
    if ((st = parse_num(p, what, length, &out->x)) || (st = parse_num(p, what, length, &out->y)) ||
        (st = parse_num(p, what, length, &out->z)))
        return st;
    return CLS_OK;
}

static cls_status expect_kw(parser *p, const char *kw) {
    char *tok = next_token(p);
    if (!tok) return perr(p, "'%s' expects '%s' here — the line ends early", p->stmt, kw);
    if (strcmp(tok, kw)) {
        char want[64];
        snprintf(want, sizeof want, "%s", kw);
        return perr(p, "expected '%s', not '%s'", want, tok);
    }
    return CLS_OK;
}

static cls_status expect_end(parser *p) {
    char *tok = next_token(p);
    if (tok) return perr(p, "unexpected '%s' at the end of '%s'", tok, p->stmt);
    return CLS_OK;
}

static cls_status parse_reflectance(parser *p, double *r) {
    cls_status st = expect_kw(p, "reflectance");
    if (!st) st = parse_num(p, "reflectance", 0, r);
    if (st) return st;
    if (!(*r >= 0 && *r <= 1)) {
        char b[64];
        snprintf(b, sizeof b, "%g", *r);
        return perr(p, "reflectance must lie in [0, 1], not %s%s", b, "");
    }
    return CLS_OK;
}

static cls_status add_quad(parser *p, cls_scene *s, int *cap, cls_vec3 o, cls_vec3 e1, cls_vec3 e2, double refl) {
    cls_vec3 n = cls_v3_cross(e1, e2);
    double ln = cls_v3_len(n);
    if (!(cls_v3_len(e1) > 0) || !(cls_v3_len(e2) > 0))
        return perr(p, "a quad edge has zero length%s%s — give two non-zero edges", "", "");
    if (!(ln > 1e-12 * cls_v3_len(e1) * cls_v3_len(e2)))
        return perr(p, "the quad's edges are parallel%s%s — it has no area", "", "");
    if (s->nquads == *cap) {
        int nc = *cap ? *cap * 2 : 16;
        if (nc > 1 << 20) return cls_error(p->ctx, CLS_ERR_LIMIT, p->path, p->line, "more than %d quads", 1 << 20);
        cls_quad *q = realloc(s->quads, (size_t)nc * sizeof *q);
        if (!q) return cls_error(p->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the scene's quads");
        s->quads = q;
        *cap = nc;
    }
    cls_quad *q = &s->quads[s->nquads++];
    q->origin = o; q->e1 = e1; q->e2 = e2;
    q->normal = cls_v3_scale(n, 1.0 / ln);
    q->reflectance = refl;
    q->line = p->line;
    return CLS_OK;
}

/* Rotation whose columns are the lamp axes in world: z = aim, y = up made perpendicular,
 * x = y x z (right-handed). */
static int make_pose(cls_scene_light *l, cls_vec3 aim, cls_vec3 up, int have_up) {
    cls_vec3 z = cls_v3_norm(aim);
    if (!(cls_v3_len(z) > 0.5)) return -1;
    if (!have_up) up = fabs(z.y) < 0.9 ? cls_v3(0, 1, 0) : cls_v3(1, 0, 0);
    cls_vec3 y = cls_v3_sub(up, cls_v3_scale(z, cls_v3_dot(up, z)));
    if (!(cls_v3_len(y) > 1e-9 * (cls_v3_len(up) > 0 ? cls_v3_len(up) : 1))) return -2;
    y = cls_v3_norm(y);
    cls_vec3 x = cls_v3_cross(y, z);
    cls_vec3 c[3] = {x, y, z};
    for (int j = 0; j < 3; j++) {
        l->R[0][j] = c[j].x;
        l->R[1][j] = c[j].y;
        l->R[2][j] = c[j].z;
    }
    return 0;
}

/* Opens the source of a light: lamp:NAME or a .cls.exr path (relative to `dir`, the scene's
 * folder, and inside it unless cls_limits.allow_outside; `dir` NULL — a light given on the
 * command line — as given). */
static cls_status open_source(parser *p, cls_scene_light *l, const char *spec, const char *dir) {
    cls_status st;
    if (!strncmp(spec, "lamp:", 5)) {
        if (!p->opts.open_emitter)
            return cls_error(p->ctx, CLS_ERR_USAGE, p->path, p->line,
                             "light '%s': this program opens no lamp:NAME lights (cls_scene_opts.open_emitter is "
                             "NULL) — give a canned source (.cls.exr)", spec);
        st = p->opts.open_emitter(&l->em, p->ctx, spec + 5, p->opts.open_user);
        if (!st && !l->em.radiance) st = cls_error(p->ctx, CLS_ERR_INTERNAL, NULL, 0, "the emitter has no radiance");
        if (st) {
            /* keep the registry's list of names, add where it was asked for */
            char msg[1024];
            snprintf(msg, sizeof msg, "%s", cls_ctx_message(p->ctx));
            return cls_error(p->ctx, CLS_ERR_INPUT, p->path, p->line, "light '%s': %s", spec, msg);
        }
        l->box = l->em.box;
        return CLS_OK;
    }
    char *full;
    if (dir) {
        int where = cls_path_inside(dir, spec, &full);
        if (where < 0) { free(full); return cls_error(p->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); }
        if (where == 1 && !cls_ctx_limits(p->ctx)->allow_outside) {
            free(full);
            return cls_error(p->ctx, CLS_ERR_INPUT, p->path, p->line,
                             "light '%s' leads outside the scene's folder %s — keep the canned source beside the scene, "
                             "or pass --allow-outside", spec, dir);
        }
    } else {
        full = strdup(spec);
        if (!full) return cls_error(p->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    st = cls_lf_read_exr(&l->lf, p->ctx, full);
    if (st) {
        char msg[1024];
        snprintf(msg, sizeof msg, "%s", cls_ctx_message(p->ctx));
        free(full);
        return cls_error(p->ctx, st == CLS_ERR_NOMEM ? st : (st == CLS_ERR_IO ? CLS_ERR_IO : CLS_ERR_INPUT),
                         p->path, p->line, "light '%s': %s", spec, msg);
    }
    free(full);
    l->box = l->lf->box;
    return CLS_OK;
}

static cls_status parse_camera(parser *p, cls_scene *s, cls_ctx *ctx) {
    cls_camera *c = &s->cam;
    cls_status st;
    double w, h;
    if ((st = expect_kw(p, "eye")) || (st = parse_vec(p, "eye", 1, &c->eye)) || (st = expect_kw(p, "look")) ||
        (st = parse_vec(p, "look", 1, &c->look)) || (st = expect_kw(p, "up")) || (st = parse_vec(p, "up", 0, &c->up)) ||
        (st = expect_kw(p, "fov")) || (st = parse_num(p, "fov (degrees)", 0, &c->fov_deg)) || (st = expect_kw(p, "res")) ||
        (st = parse_num(p, "res width", 0, &w)) || (st = parse_num(p, "res height", 0, &h)) || (st = expect_end(p)))
        return st;
    if (!(c->fov_deg > 0 && c->fov_deg < 180)) return perr(p, "fov must lie in (0, 180) degrees%s%s", "", "");
    if (!(w >= 1 && h >= 1 && w <= 1 << 20 && h <= 1 << 20 && w == floor(w) && h == floor(h)))
        return perr(p, "res wants two positive whole numbers (width height)%s%s", "", "");
    size_t px;
    if (!cls_size_mul(&px, (size_t)w, (size_t)h) || px > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, p->path, p->line, "res %.0f x %.0f exceeds the limit of %zu pixels",
                         w, h, cls_ctx_limits(ctx)->max_image_pixels);
    c->width = (int)w;
    c->height = (int)h;
    cls_vec3 f = cls_v3_sub(c->look, c->eye);
    if (!(cls_v3_len(f) > 0)) return perr(p, "the camera's look point equals its eye%s%s", "", "");
    if (!(cls_v3_len(cls_v3_cross(cls_v3_norm(f), c->up)) > 1e-9))
        return perr(p, "the camera's up is zero or parallel to its view direction%s%s", "", "");
    return CLS_OK;
}

static cls_status parse_light(parser *p, cls_scene *s, int *cap, const char *dir) {
    const char *override = p->opts.light_override;
    char *src = next_token(p);
    if (!src) return perr(p, "'light' expects a source (F.cls.exr, lamp:NAME or @light)%s%s", "", "");
    cls_vec3 pos = cls_v3(0, 0, 0), aim = cls_v3(0, 0, -1), up = cls_v3(0, 1, 0);
    int have_up = 0;
    double scale = 1.0;
    cls_status st;
    char *tok;
    while ((tok = next_token(p))) {
        if (!strcmp(tok, "position")) st = parse_vec(p, "position", 1, &pos);
        else if (!strcmp(tok, "aim")) st = parse_vec(p, "aim", 0, &aim);
        else if (!strcmp(tok, "up")) { st = parse_vec(p, "up", 0, &up); have_up = 1; }
        else if (!strcmp(tok, "scale")) {
            st = parse_num(p, "scale", 0, &scale);
            if (!st && !(scale >= 0)) st = perr(p, "scale must not be negative%s%s", "", "");
        } else st = perr(p, "unknown light option '%s' (known: position, aim, up, scale)%s", tok, "");
        if (st) return st;
    }
    const char *spec = src;
    const char *sdir = dir;
    if (!strcmp(src, "@light")) {
        if (!override) return perr(p, "the light is '@light', which a light given on the command line replaces%s%s — pass one (--light F.cls.exr or lamp:NAME)", "", "");
        spec = override;
        sdir = NULL;
    }
    if (s->nlights == *cap) {
        int nc = *cap ? *cap * 2 : 4;
        if (nc > 4096) return cls_error(p->ctx, CLS_ERR_LIMIT, p->path, p->line, "more than 4096 lights");
        cls_scene_light *l = realloc(s->lights, (size_t)nc * sizeof *l);
        if (!l) return cls_error(p->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        s->lights = l;
        *cap = nc;
    }
    cls_scene_light *l = &s->lights[s->nlights];
    memset(l, 0, sizeof *l);
    int pr = make_pose(l, aim, up, have_up);
    if (pr == -1) return perr(p, "the light's aim must be a non-zero direction%s%s", "", "");
    if (pr == -2) return perr(p, "the light's up is zero or parallel to its aim%s%s", "", "");
    l->t = pos;
    l->scale = scale;
    l->spec = strdup(spec);
    if (!l->spec) return cls_error(p->ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    s->nlights++; /* owned from here on, freed with the scene */
    return open_source(p, l, spec, sdir);
}

/* One line of f into *buf (grown as needed, NUL-terminated, the newline kept), reading at most
 * max + 1 bytes of it: a longer line is not read further, so memory stays bounded by the
 * limit (getline would read a line of any length first). Returns the length, -1 at the end of
 * the file, -2 for a line longer than max, -3 out of memory. */
static ssize_t read_line(FILE *f, char **buf, size_t *cap, size_t max) {
    size_t n = 0;
    for (;;) {
        if (n + 2 > *cap) {
            size_t c = *cap ? 2 * *cap : 256;
            if (c > max + 2) c = max + 2;
            if (c <= *cap) return -2;
            char *b = realloc(*buf, c);
            if (!b) return -3;
            *buf = b;
            *cap = c;
        }
        int ch = getc(f);
        if (ch == EOF) break;
        (*buf)[n++] = (char)ch;
        if (ch == '\n') break;
        if (n > max) return -2;
    }
    (*buf)[n] = 0;
    return n == 0 && (feof(f) || ferror(f)) ? -1 : (ssize_t)n;
}

void cls_scene_opts_default(cls_scene_opts *o) { *o = (cls_scene_opts){0}; }

cls_status cls_scene_load(cls_scene **out, cls_ctx *ctx, const char *path, const cls_scene_opts *o) {
    if (!out || !path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_scene_load: NULL argument");
    *out = NULL;
    int fd = cls_open_input(path);
    FILE *f = fd >= 0 ? fdopen(fd, "r") : NULL;
    if (!f) {
        int e = errno;
        if (fd >= 0) close(fd);
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open the scene file: %s", cls_input_error(e));
    }
    cls_scene *s = calloc(1, sizeof *s);
    char *dir = strdup(path);
    if (!s || !dir) { fclose(f); free(s); free(dir); return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); }
    s->path = strdup(path);
    char *slash = strrchr(dir, '/');
    if (slash) { if (slash == dir) slash[1] = '\0'; else *slash = '\0'; } else { dir[0] = '.'; dir[1] = '\0'; }
    parser p = {ctx, path, 0, NULL, NULL, {0}};
    if (o) p.opts = *o;
    int qcap = 0, lcap = 0, have_cam = 0;
    cls_status st = s->path ? CLS_OK : cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    size_t maxs = cls_ctx_limits(ctx)->max_string;
    char *buf = NULL;
    size_t bcap = 0;
    ssize_t len;
    while (!st && (len = read_line(f, &buf, &bcap, maxs)) != -1) {
        p.line++;
        if (len == -3) { st = cls_error(ctx, CLS_ERR_NOMEM, path, p.line, "out of memory"); break; }
        if (len == -2) { st = cls_error(ctx, CLS_ERR_LIMIT, path, p.line, "line longer than %zu bytes", maxs); break; }
        if (memchr(buf, '\0', (size_t)len)) { st = perr(&p, "NUL byte in the line%s%s — not a text scene file", "", ""); break; }
        char *hash = strchr(buf, '#');
        if (hash) *hash = '\0';
        p.cur = buf;
        char *kw = next_token(&p);
        if (!kw) continue;
        p.stmt = kw;
        if (!strcmp(kw, "camera")) {
            if (have_cam) st = perr(&p, "a second camera%s%s — a scene has one", "", "");
            else st = parse_camera(&p, s, ctx);
            have_cam = 1;
        } else if (!strcmp(kw, "quad")) {
            cls_vec3 o, e1, e2;
            double r;
            if (!(st = expect_kw(&p, "origin")) && !(st = parse_vec(&p, "origin", 1, &o)) && !(st = expect_kw(&p, "edge1")) &&
                !(st = parse_vec(&p, "edge1", 1, &e1)) && !(st = expect_kw(&p, "edge2")) && !(st = parse_vec(&p, "edge2", 1, &e2)) &&
                !(st = parse_reflectance(&p, &r)) && !(st = expect_end(&p)))
                st = add_quad(&p, s, &qcap, o, e1, e2, r);
        } else if (!strcmp(kw, "box")) {
            cls_vec3 a, b;
            double r;
            if (!(st = expect_kw(&p, "min")) && !(st = parse_vec(&p, "min", 1, &a)) && !(st = expect_kw(&p, "max")) &&
                !(st = parse_vec(&p, "max", 1, &b)) && !(st = parse_reflectance(&p, &r)) && !(st = expect_end(&p))) {
                if (!(b.x > a.x && b.y > a.y && b.z > a.z)) st = perr(&p, "box max must exceed min on every axis%s%s", "", "");
                else {
                    cls_vec3 dx = cls_v3(b.x - a.x, 0, 0), dy = cls_v3(0, b.y - a.y, 0), dz = cls_v3(0, 0, b.z - a.z);
                    /* six faces, e1 x e2 pointing outward */
                    if (!st) st = add_quad(&p, s, &qcap, a, dy, dx, r);                     /* -z */
                    if (!st) st = add_quad(&p, s, &qcap, cls_v3_add(a, dz), dx, dy, r);     /* +z */
                    if (!st) st = add_quad(&p, s, &qcap, a, dx, dz, r);                     /* -y */
                    if (!st) st = add_quad(&p, s, &qcap, cls_v3_add(a, dy), dz, dx, r);     /* +y */
                    if (!st) st = add_quad(&p, s, &qcap, a, dz, dy, r);                     /* -x */
                    if (!st) st = add_quad(&p, s, &qcap, cls_v3_add(a, dx), dy, dz, r);     /* +x */
                }
            }
        } else if (!strcmp(kw, "light")) {
            st = parse_light(&p, s, &lcap, dir);
        } else {
            st = perr(&p, "unknown statement '%s' (known: camera, quad, box, light)%s", kw, "");
        }
    }
    if (!st && ferror(f)) st = cls_error(ctx, CLS_ERR_IO, path, p.line, "read error: %s", strerror(errno));
    free(buf);
    fclose(f);
    free(dir);
    if (!st && !have_cam) st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "no camera — add 'camera eye X Y Z look X Y Z up X Y Z fov DEG res W H'");
    if (!st && s->nlights == 0) st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "no light — add 'light SOURCE [position X Y Z] [aim X Y Z]'");
    if (st) { cls_scene_free(s); return st; }
    *out = s;
    return CLS_OK;
}
