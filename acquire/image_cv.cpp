// image_cv.cpp — raw camera images through OpenCV's imgcodecs (cls_raw_read, cls_raw_write).
// A thin adapter: C interface, every C++ exception caught and turned into a cls error. No
// global state (no setenv, no static buffers), so frames are read from several threads.
//
// Reading: the file's first bytes pick the kind (PNG, TIFF, OpenEXR). PNG files are walked
// chunk by chunk before decoding, so a truncated file is a clear error (and libpng, whose
// default handler prints, is not reached) and an absurd size is refused before memory is
// taken. PNG and TIFF are decoded by cv::imread; OpenEXR by the project's own reader,
// cls_image_read_exr (see read_exr for why not OpenCV).
// Writing: PNG/TIFF are encoded in memory (cv::imencode) and written through a temporary
// file and rename; EXR is written with the OpenEXR C library (core's cls_image_write_exr) so that the
// result does not depend on how OpenCV was built.
#include "cls_acquire.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

extern "C" {
// acquire/image_exr_probe.c
int cls_raw_exr_probe(const char *path, int *channels, long *w, long *h);
}

namespace {

enum kind { K_UNKNOWN, K_PNG, K_TIFF, K_EXR };

const char *depth_name(int depth) {
    switch (depth) {
    case CV_8U: return "8-bit unsigned";
    case CV_8S: return "8-bit signed";
    case CV_16U: return "16-bit unsigned";
    case CV_16S: return "16-bit signed";
    case CV_32S: return "32-bit signed integer";
    case CV_32F: return "32-bit float";
    case CV_64F: return "64-bit float";
    case CV_16F: return "16-bit float";
    default: return "unknown";
    }
}

uint32_t be32(const unsigned char *p) {
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

// Reads exactly n bytes at offset off; 0 on a short read or error.
int read_at(int fd, unsigned char *buf, size_t n, off_t off) {
    size_t done = 0;
    while (done < n) {
        ssize_t r = pread(fd, buf + done, n - done, off + (off_t)done);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) return 0;
        done += (size_t)r;
    }
    return 1;
}

// Walks the PNG chunk list: every chunk must lie within the file, IHDR first, IEND last.
// Gives the IHDR size. Returns CLS_OK or an error naming what is wrong.
cls_status png_walk(cls_ctx *ctx, const char *path, int fd, off_t size, long *w, long *h) {
    unsigned char b[8 + 13];
    off_t off = 8;
    int n = 0;
    for (;;) {
        if (off + 8 > size)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated PNG file: ends at byte %lld without the IEND chunk — the file is incomplete",
                             (long long)size);
        if (!read_at(fd, b, 8, off)) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: read error");
        uint32_t len = be32(b);
        char type[5] = {(char)b[4], (char)b[5], (char)b[6], (char)b[7], 0};
        if (len > 0x7fffffffu)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged PNG file: chunk %d at byte %lld claims %u bytes", n,
                             (long long)off, len);
        if (n == 0) {
            if (strcmp(type, "IHDR") != 0 || len != 13)
                return cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged PNG file: the first chunk is not a valid IHDR");
            if (!read_at(fd, b + 8, 13, off + 8))
                return cls_error(ctx, CLS_ERR_INPUT, path, 0, "truncated PNG file: the header chunk is incomplete");
            *w = (long)be32(b + 8);
            *h = (long)be32(b + 12);
        }
        off_t end = off + 12 + (off_t)len; // length, type, data, CRC
        if (end > size)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated PNG file: chunk %s at byte %lld needs %lld bytes, the file has %lld — the file is incomplete",
                             type, (long long)off, (long long)end, (long long)size);
        if (strcmp(type, "IEND") == 0) return CLS_OK;
        off = end;
        n++;
    }
}

// Copies a decoded one-channel Mat into a malloc'ed float image (what cls_image_free frees).
cls_status mat_to_image(cls_image *out, cls_ctx *ctx, const char *path, const cv::Mat &m) {
    size_t npix = (size_t)m.cols * (size_t)m.rows;
    float *data = (float *)malloc(npix * sizeof(float));
    if (!data) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a %d x %d image", m.cols, m.rows);
    for (int y = 0; y < m.rows; y++) {
        float *dst = data + (size_t)y * (size_t)m.cols;
        switch (m.depth()) {
        case CV_8U: { const uint8_t *s = m.ptr<uint8_t>(y); for (int x = 0; x < m.cols; x++) dst[x] = s[x]; break; }
        case CV_16U: { const uint16_t *s = m.ptr<uint16_t>(y); for (int x = 0; x < m.cols; x++) dst[x] = s[x]; break; }
        default: {
            const float *s = m.ptr<float>(y);
            for (int x = 0; x < m.cols; x++) {
                if (!std::isfinite(s[x])) {
                    free(data);
                    return cls_error(ctx, CLS_ERR_INPUT, path, 0, "pixel (%d, %d) is %s — raw counts must be finite", x, y,
                                     std::isnan(s[x]) ? "NaN" : "infinite");
                }
                dst[x] = s[x];
            }
        }
        }
    }
    out->w = m.cols;
    out->h = m.rows;
    out->data = data;
    return CLS_OK;
}

cls_status check_size(cls_ctx *ctx, const char *path, long w, long h, int expect_w, int expect_h) {
    if (expect_w > 0 && expect_h > 0 && (w != expect_w || h != expect_h))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "image is %ld x %ld pixels, expected %d x %d", w,
                         h, expect_w, expect_h);
    return CLS_OK;
}

// OpenEXR through the project's reader (OpenEXR C library), never through OpenCV: OpenCV
// 4.x decodes EXR only when OPENCV_IO_ENABLE_OPENEXR is set (Debian's build turns it on,
// upstream's default is off), and when it is off every imread throws and logs a warning to
// stderr. Setting the variable from a library would be global state. So the result does not
// depend on how OpenCV was built or configured.
cls_status read_exr(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h) {
    int nch = 0;
    long pw = 0, ph = 0;
    if (cls_raw_exr_probe(path, &nch, &pw, &ph)) {
        // refuse before decoding: colour, a wrong size, an absurd size
        if (nch != 1) return cls_error(ctx, CLS_ERR_INPUT, path, 0, "expected one channel (raw counts), found %d", nch);
        cls_status st = check_size(ctx, path, pw, ph, expect_w, expect_h);
        if (st != CLS_OK) return st;
    } // else cls_image_read_exr gives the reason
    float *data = nullptr;
    int w = 0, h = 0;
    cls_status st = cls_image_read_exr(&data, &w, &h, ctx, path);
    if (st != CLS_OK) return st;
    if ((st = check_size(ctx, path, w, h, expect_w, expect_h)) != CLS_OK) {
        free(data);
        return st;
    }
    out->w = w;
    out->h = h;
    out->data = data;
    return CLS_OK;
}

cls_status raw_read(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h) {
    // Open it ourselves first: a clear message for a missing file, and OpenCV (which logs a
    // warning to stderr for a file it cannot open) only sees files that exist.
    int fd = cls_open_input(path);
    if (fd < 0 && (errno == EINVAL || errno == EISDIR))
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s", cls_input_error(errno));
    if (fd < 0)
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s — check the path", strerror(errno));
    struct stat sb;
    if (fstat(fd, &sb) != 0) {
        close(fd);
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s", strerror(errno));
    }
    unsigned char magic[8] = {0};
    kind k = K_UNKNOWN;
    if (sb.st_size >= 8 && read_at(fd, magic, 8, 0)) {
        static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
        if (memcmp(magic, png_sig, 8) == 0) k = K_PNG;
        else if ((magic[0] == 'I' && magic[1] == 'I' && (magic[2] == 42 || magic[2] == 43) && magic[3] == 0) ||
                 (magic[0] == 'M' && magic[1] == 'M' && magic[2] == 0 && (magic[3] == 42 || magic[3] == 43)))
            k = K_TIFF;
        else if (magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01) k = K_EXR;
    }
    if (k == K_UNKNOWN) {
        close(fd);
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "cannot read image: not a PNG, TIFF or OpenEXR file (%lld bytes, starting %02x %02x %02x %02x)",
                         (long long)sb.st_size, magic[0], magic[1], magic[2], magic[3]);
    }
    if (k == K_PNG) {
        long w = 0, h = 0;
        cls_status st = png_walk(ctx, path, fd, sb.st_size, &w, &h);
        if (st == CLS_OK && (w < 1 || h < 1 || (double)w * (double)h > (double)cls_ctx_limits(ctx)->max_image_pixels))
            st = cls_error(ctx, CLS_ERR_LIMIT, path, 0, "image of %ld x %ld pixels is empty or beyond the limit of %zu pixels",
                           w, h, cls_ctx_limits(ctx)->max_image_pixels);
        if (st == CLS_OK) st = check_size(ctx, path, w, h, expect_w, expect_h);
        if (st != CLS_OK) {
            close(fd);
            return st;
        }
    }
    close(fd);

    if (k == K_EXR) return read_exr(out, ctx, path, expect_w, expect_h);
    cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH);
    if (m.empty()) {
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "cannot read image: OpenCV cannot decode this %s file — is it complete?",
                         k == K_PNG ? "PNG" : "TIFF");
    }
    if (m.dims != 2 || m.cols < 1 || m.rows < 1)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "cannot read image: not a two-dimensional image");
    if (m.channels() != 1)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "expected one channel (raw counts), found %d", m.channels());
    int d = m.depth();
    if (d != CV_8U && d != CV_16U && d != CV_32F)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "unsupported pixel depth %s — raw images are 8- or 16-bit unsigned (PNG, TIFF) or 32-bit float (EXR)",
                         depth_name(d));
    if ((double)m.cols * (double)m.rows > (double)cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "image of %d x %d pixels is beyond the limit of %zu pixels", m.cols,
                         m.rows, cls_ctx_limits(ctx)->max_image_pixels);
    cls_status st = check_size(ctx, path, m.cols, m.rows, expect_w, expect_h);
    if (st != CLS_OK) return st;
    return mat_to_image(out, ctx, path, m);
}

// Lower-case extension of the file name ("" when none).
void extension_of(const char *path, char ext[8]) {
    ext[0] = 0;
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base || strlen(dot) >= 8) return;
    size_t i = 0;
    for (; dot[i]; i++) ext[i] = (char)((dot[i] >= 'A' && dot[i] <= 'Z') ? dot[i] - 'A' + 'a' : dot[i]);
    ext[i] = 0;
}

// Writes the whole buffer to a temporary file next to `path`, then renames it into place.
cls_status write_file_atomic(cls_ctx *ctx, const char *path, const std::vector<uchar> &buf) {
    std::vector<char> tmp(strlen(path) + 16);
    snprintf(tmp.data(), tmp.size(), "%s.XXXXXX", path);
    int fd = mkstemp(tmp.data());
    if (fd < 0)
        return cls_error(ctx, CLS_ERR_IO, path, 0,
                         "cannot create a temporary file next to it: %s — check that the directory exists and is writable",
                         strerror(errno));
    (void)fchmod(fd, 0644);
    cls_status st = CLS_OK;
    size_t done = 0;
    while (done < buf.size() && st == CLS_OK) {
        ssize_t r = write(fd, buf.data() + done, buf.size() - done);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write: %s — check free space", strerror(errno));
        else done += (size_t)r;
    }
    /* No fsync: the temporary file and rename keep a failing or killed run from leaving a half
     * image; durability against a system crash is not worth a disk flush per image (a set
     * holds thousands, written into a directory that is itself renamed into place). */
    if (close(fd) != 0 && st == CLS_OK)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot close the file: %s — check free space", strerror(errno));
    if (st == CLS_OK && rename(tmp.data(), path) != 0)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot rename %s into place: %s", tmp.data(), strerror(errno));
    if (st != CLS_OK) unlink(tmp.data());
    return st;
}

cls_status raw_write(cls_ctx *ctx, const char *path, const cls_image *im) {
    if (!im || !im->data || im->w < 1 || im->h < 1)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_raw_write: empty image");
    size_t npix = (size_t)im->w * (size_t)im->h;
    if (npix > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "image of %d x %d pixels is beyond the limit", im->w, im->h);
    // The reader refuses non-finite values: never write a file it would not accept.
    for (size_t i = 0; i < npix; i++)
        if (!std::isfinite(im->data[i]))
            return cls_error(ctx, CLS_ERR_USAGE, path, 0, "pixel (%zu, %zu) is not finite — refusing to write it",
                             i % (size_t)im->w, i / (size_t)im->w);
    char ext[8];
    extension_of(path, ext);
    if (strcmp(ext, ".exr") == 0) return cls_image_write_exr(ctx, path, im);
    if (strcmp(ext, ".png") != 0 && strcmp(ext, ".tif") != 0 && strcmp(ext, ".tiff") != 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cannot tell the image format from the name — use .png, .tif or .exr");
    cls_status cst = cls_check_output(ctx, path);
    if (cst != CLS_OK) return cst;
    cv::Mat m(im->h, im->w, CV_16U);
    for (int y = 0; y < im->h; y++) {
        const float *s = im->data + (size_t)y * (size_t)im->w;
        uint16_t *d = m.ptr<uint16_t>(y);
        for (int x = 0; x < im->w; x++) {
            double v = std::floor((double)s[x] + 0.5); // round half up, then clamp
            d[x] = (uint16_t)(v < 0 ? 0 : v > 65535 ? 65535 : v);
        }
    }
    std::vector<uchar> buf;
    std::vector<int> params;
    if (strcmp(ext, ".png") == 0) params = {cv::IMWRITE_PNG_COMPRESSION, 1}; // noisy raw data: speed over size
    if (!cv::imencode(strcmp(ext, ".png") == 0 ? ".png" : ".tiff", m, buf, params))
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "OpenCV could not encode the image");
    return write_file_atomic(ctx, path, buf);
}

} // namespace

extern "C" cls_status cls_raw_read(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_raw_read: NULL output");
    out->w = out->h = 0;
    out->data = nullptr;
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_raw_read: no path");
    try {
        return raw_read(out, ctx, path, expect_w, expect_h);
    } catch (const cv::Exception &e) {
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "cannot read image: OpenCV: %s", e.what());
    } catch (const std::bad_alloc &) {
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory while reading the image");
    } catch (const std::exception &e) {
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cannot read image: %s", e.what());
    } catch (...) {
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cannot read image: unknown C++ exception");
    }
}

extern "C" cls_status cls_raw_write(cls_ctx *ctx, const char *path, const cls_image *im) {
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_raw_write: no path");
    try {
        return raw_write(ctx, path, im);
    } catch (const cv::Exception &e) {
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cannot write image: OpenCV: %s", e.what());
    } catch (const std::bad_alloc &) {
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory while writing the image");
    } catch (const std::exception &e) {
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cannot write image: %s", e.what());
    } catch (...) {
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cannot write image: unknown C++ exception");
    }
}
