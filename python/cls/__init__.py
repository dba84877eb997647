"""cls — canned light sources from Python, over the shared library libcls (ctypes + numpy).

    import cls
    src = cls.Source("lamp.cls.exr")         # a .cls.exr, a TM-25 file, IES / EULUMDAT, lamp:NAME
    src.flux()                               # lumens (W for radiometric sources); src.box()
    E = src.plane(z=0.3, size=1.0, n=128)    # illuminance on the receiver plane z, as cls render
    src.illuminance(points, normals)         # canned sources and lamps: at any points
    src.radiance(points, directions)         # canned sources
    src.intensity(directions)                # far field: canned sources and IES / EULUMDAT files
    cls.info("luminaire.ldt")                # a summary dict of any supported file

The library is found through $CLS_LIBRARY (a path to libcls.so), else the system's loader
(`libcls.so.0.1`, as `cmake --install` or the Debian package puts it). docs/PYTHON.md.
"""
import ctypes
import ctypes.util
import math
import os

import numpy as np

__all__ = ["Error", "Source", "info", "version", "library_path"]

CANNED, TM25, LAMP, FARFIELD = 0, 1, 2, 3
_KINDS = {CANNED: "canned", TM25: "tm25", LAMP: "lamp", FARFIELD: "farfield"}


class Error(Exception):
    """A failed libcls call; the message is the library's ("path:line: what — hint")."""


class _Vec3(ctypes.Structure):
    _fields_ = [("x", ctypes.c_double), ("y", ctypes.c_double), ("z", ctypes.c_double)]


class _Receiver(ctypes.Structure):
    _fields_ = [("z_m", ctypes.c_double), ("size_m", ctypes.c_double), ("n", ctypes.c_int), ("sub", ctypes.c_int)]


class _Box(ctypes.Structure):
    _fields_ = [("min", _Vec3), ("max", _Vec3)]


class _Tm25Summary(ctypes.Structure):  # cls_tm25_summary (acquire/cls_acquire.h)
    _fields_ = [("rays", ctypes.c_uint64), ("flux_lm", ctypes.c_double), ("flux_W", ctypes.c_double), ("bbox", _Box)]


class _Summary(ctypes.Structure):  # cls_farfield_summary (core/cls_farfield.h)
    _fields_ = [("flux_lm", ctypes.c_double), ("lamp_flux_lm", ctypes.c_double), ("lor", ctypes.c_double),
                ("lor_integrated", ctypes.c_double), ("max_cd", ctypes.c_double),
                ("beam_angle_ies_deg", ctypes.c_double), ("field_angle_ies_deg", ctypes.c_double),
                ("beam_angle_cie_deg", ctypes.c_double), ("zonal_lm", ctypes.c_double * 18),
                ("downward_fraction", ctypes.c_double)]


class _Ugr(ctypes.Structure):  # cls_ugr_table (photometry/cls_photometry.h)
    _fields_ = [("spacing_h", ctypes.c_double), ("flux_lm", ctypes.c_double), ("correction", ctypes.c_double),
                ("rooms", (ctypes.c_double * 2) * 19), ("reflectances", (ctypes.c_double * 3) * 5),
                ("crosswise", (ctypes.c_double * 5) * 19), ("endwise", (ctypes.c_double * 5) * 19),
                ("crosswise_1000", (ctypes.c_double * 5) * 19), ("endwise_1000", (ctypes.c_double * 5) * 19)]


def _load():
    path = os.environ.get("CLS_LIBRARY") or ctypes.util.find_library("cls") or "libcls.so.0.1"
    lib = ctypes.CDLL(path)
    P, D, I, S = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_char_p
    sig = {
        "cls_version": (S, []),
        "cls_ctx_create": (I, [ctypes.POINTER(P)]),
        "cls_ctx_free": (None, [P]),
        "cls_ctx_message": (S, [P]),
        "cls_source_new": (P, [P, S]),
        "cls_source_delete": (None, [P]),
        "cls_source_kind_of": (I, [P]),
        "cls_source_quantity_of": (I, [P]),
        "cls_source_lightfield": (P, [P]),
        "cls_source_farfield_table": (P, [P]),
        "cls_source_default_size": (D, [P, D]),
        "cls_source_tm25": (P, [P]),
        "cls_source_lamp": (P, [P]),
        "cls_source_box": (_Box, [P]),
        "cls_tm25_rewind": (I, [P]),
        "cls_tm25_scan": (I, [P, ctypes.POINTER(_Tm25Summary)]),
        "cls_lamp_flux": (D, [P]),
        "cls_receiver_default_sub": (I, [I]),
        "cls_source_receiver": (I, [P, P, ctypes.POINTER(_Receiver), ctypes.POINTER(D), ctypes.POINTER(D),
                                    ctypes.POINTER(D)]),
        "cls_lf_total_flux": (I, [ctypes.POINTER(D), P, P]),
        "cls_lf_radiance": (D, [P, _Vec3, _Vec3]),
        "cls_lf_illuminance": (D, [P, _Vec3, _Vec3, I]),
        "cls_lf_intensity": (D, [P, _Vec3, I]),
        "cls_farfield_intensity": (D, [P, _Vec3]),
        "cls_farfield_flux": (D, [P]),
        "cls_farfield_summarize": (None, [P, ctypes.POINTER(_Summary)]),
        "cls_ugr_table_compute": (I, [P, P, D, ctypes.POINTER(_Ugr)]),
    }
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    return lib, path


_lib, library_path = _load()


def version():
    """The version of the libcls in use."""
    return _lib.cls_version().decode()


class _Ctx:
    def __init__(self):
        p = ctypes.c_void_p()
        if _lib.cls_ctx_create(ctypes.byref(p)) != 0:
            raise MemoryError("cls_ctx_create failed")
        self.p = p

    def error(self):
        m = _lib.cls_ctx_message(self.p)
        return Error(m.decode(errors="replace") if m else "libcls failed without a message")

    def __del__(self):
        if getattr(self, "p", None):
            _lib.cls_ctx_free(self.p)
            self.p = None


def _vecs(a, name):
    a = np.asarray(a, dtype=float)
    one = a.ndim == 1
    a = np.atleast_2d(a)
    if a.shape[-1] != 3:
        raise ValueError("%s: expected 3-vectors (shape (3,) or (N, 3)), not shape %s" % (name, a.shape))
    return a, one


def _unit(a):
    n = np.linalg.norm(a, axis=1, keepdims=True)
    if np.any(~(n > 0)):
        raise ValueError("a direction of zero length (or NaN)")
    return a / n


class Source:
    """Any source `cls render` and `cls verify` take: a canned light source (.cls.exr), a TM-25
    ray file, an IES or EULUMDAT file, or lamp:NAME (a synthetic lamp with an exact light field).
    The file is read once; close() (or the end of a `with` block) frees it."""

    def __init__(self, spec):
        self._ctx = _Ctx()
        self._p = _lib.cls_source_new(self._ctx.p, os.fsencode(spec))
        if not self._p:
            raise self._ctx.error()
        self.spec = spec
        self.kind = _KINDS[_lib.cls_source_kind_of(self._p)]
        # "lm" for photometric sources, "W" for radiometric ones (the unit of flux())
        self.flux_unit = "W" if _lib.cls_source_quantity_of(self._p) == 1 else "lm"

    def close(self):
        if self._p:
            _lib.cls_source_delete(self._p)
            self._p = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        self.close()

    def _lf(self):
        lf = _lib.cls_source_lightfield(self._p) if self._p else None
        if not lf:
            raise Error("%s: not a canned light source (a .cls.exr): it is %s" % (self.spec, self.kind))
        return lf

    def _ff(self):
        ff = _lib.cls_source_farfield_table(self._p) if self._p else None
        if not ff:
            raise Error("%s: not an IES or EULUMDAT file: it is %s" % (self.spec, self.kind))
        return ff

    def box(self):
        """The source's box as ((x0, y0, z0), (x1, y1, z1)) in metres: a canned source's, a
        lamp's, the start points' extent of a ray file, a far-field file's luminous opening."""
        b = _lib.cls_source_box(self._p)
        return ((b.min.x, b.min.y, b.min.z), (b.max.x, b.max.y, b.max.z))

    def rays(self):
        """A TM-25 file's summary from one pass over its rays: count, luminous and radiant flux
        (None where the file has no such column), the start points' box."""
        r = _lib.cls_source_tm25(self._p) if self._p else None
        if not r:
            raise Error("%s: not a TM-25 ray file: it is %s" % (self.spec, self.kind))
        s = _Tm25Summary()
        if _lib.cls_tm25_rewind(r) != 0 or _lib.cls_tm25_scan(r, ctypes.byref(s)) != 0:
            raise self._ctx.error()
        nan = lambda x: None if math.isnan(x) else x
        return {"rays": int(s.rays), "flux_lm": nan(s.flux_lm), "flux_W": nan(s.flux_W),
                "box_m": ((s.bbox.min.x, s.bbox.min.y, s.bbox.min.z), (s.bbox.max.x, s.bbox.max.y, s.bbox.max.z))}

    def flux(self):
        """Luminous flux (lm; W for radiometric sources): a canned source's reconstructed flux
        (`flux_reconstructed_lm` of cls info --json), a far-field file's integrated flux, a lamp's
        exact flux, a ray file's summed ray flux."""
        if self.kind == "canned":
            out = ctypes.c_double()
            if _lib.cls_lf_total_flux(ctypes.byref(out), self._ctx.p, self._lf()) != 0:
                raise self._ctx.error()
            return out.value
        if self.kind == "farfield":
            return _lib.cls_farfield_flux(self._ff())
        if self.kind == "lamp":
            return _lib.cls_lamp_flux(_lib.cls_source_lamp(self._p))
        r = self.rays()
        return r["flux_lm"] if r["flux_lm"] is not None else r["flux_W"]

    def plane(self, z, size=None, n=128, sub=None):
        """Illuminance (lx) on the receiver plane z (m; normal toward the lamp), size x size
        metres about the axis, n x n cells: an (n, n) array indexed [j, i] (y, x), cell means
        with sub x sub points per cell (default as cls render), sub=0 for point values. The
        same numbers as `cls render SPEC --plane z=Z --size S --res N`."""
        if not (z > 0):
            raise ValueError("z must be positive")
        size = _lib.cls_source_default_size(self._p, z) if size is None else float(size)
        sub = _lib.cls_receiver_default_sub(n) if sub is None else int(sub)
        r = _Receiver(float(z), size, int(n), sub)
        E = np.zeros(n * n, dtype=np.float64)
        ptr = E.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if _lib.cls_source_receiver(self._p, self._ctx.p, ctypes.byref(r), ptr, None, None) != 0:
            raise self._ctx.error()
        return E.reshape(n, n)

    def illuminance(self, points, normals, sub=2):
        """Illuminance (lx) of a canned source at points (N x 3, m) on surfaces with the given unit
        normals (N x 3), sub x sub uv quadrature points per uv cell (cls_lf_illuminance)."""
        lf = self._lf()
        p, one = _vecs(points, "points")
        nrm = _unit(_vecs(normals, "normals")[0])
        if len(nrm) == 1:
            nrm = np.repeat(nrm, len(p), axis=0)
        out = np.array([_lib.cls_lf_illuminance(lf, _Vec3(*a), _Vec3(*b), int(sub)) for a, b in zip(p, nrm)])
        return out[0] if one else out

    def radiance(self, points, directions):
        """Radiance (cd/m^2) of a canned source leaving points (N x 3, m) in directions (N x 3):
        the quadrilinear reconstruction (cls_lf_radiance)."""
        lf = self._lf()
        p, one = _vecs(points, "points")
        w = _unit(_vecs(directions, "directions")[0])
        if len(w) == 1:
            w = np.repeat(w, len(p), axis=0)
        out = np.array([_lib.cls_lf_radiance(lf, _Vec3(*a), _Vec3(*b)) for a, b in zip(p, w)])
        return out[0] if one else out

    def intensity(self, directions, sub=2):
        """Far-field intensity (cd) in lamp-frame directions (N x 3): a canned source's
        (cls_lf_intensity) or an IES / EULUMDAT table's (cls_farfield_intensity)."""
        w, one = _vecs(directions, "directions")
        w = _unit(w)
        if self.kind == "canned":
            lf = self._lf()
            out = np.array([_lib.cls_lf_intensity(lf, _Vec3(*a), int(sub)) for a in w])
        else:
            ff = self._ff()
            out = np.array([_lib.cls_farfield_intensity(ff, _Vec3(*a)) for a in w])
        return out[0] if one else out

    def summary(self):
        """An IES / EULUMDAT file's photometric summary (cls_farfield_summarize) as a dict."""
        s = _Summary()
        _lib.cls_farfield_summarize(self._ff(), ctypes.byref(s))
        d = {k: getattr(s, k) for k, _ in _Summary._fields_ if k != "zonal_lm"}
        d["zonal_lm"] = list(s.zonal_lm)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}

    def ugr_table(self, spacing_h=0.25):
        """The UGR table (CIE 117 tabular method, CIE 190) of an IES / EULUMDAT file: a dict as
        `ugr_table` of cls info --json, with numpy arrays of 19 x 5."""
        u = _Ugr()
        if _lib.cls_ugr_table_compute(self._ctx.p, self._ff(), float(spacing_h), ctypes.byref(u)) != 0:
            raise self._ctx.error()
        arr = lambda t: np.array([[t[r][k] for k in range(5)] for r in range(19)])
        return {"spacing_h": u.spacing_h, "flux_lm": u.flux_lm, "correction": u.correction,
                "rooms": [[u.rooms[r][0], u.rooms[r][1]] for r in range(19)],
                "reflectances": [[u.reflectances[k][i] for i in range(3)] for k in range(5)],
                "crosswise": arr(u.crosswise), "endwise": arr(u.endwise),
                "crosswise_1000lm": arr(u.crosswise_1000), "endwise_1000lm": arr(u.endwise_1000)}


def info(spec):
    """A summary of any supported file (or lamp:NAME) as a dict: its kind and box; for a canned
    source or a lamp its flux; for a TM-25 file its ray count, fluxes and box (one pass over the
    rays); for an IES / EULUMDAT file its photometric summary and UGR table (None with
    `ugr_table_note` where the file allows none)."""
    with Source(spec) as s:
        d = {"file": spec, "kind": s.kind, "box_m": s.box()}
        if s.kind in ("canned", "lamp"):
            d["flux_" + s.flux_unit] = s.flux()   # units in the key, as cls --json (docs/CLI.md)
        elif s.kind == "tm25":
            d.update(s.rays())
        elif s.kind == "farfield":
            d.update(s.summary())
            try:
                d["ugr_table"] = s.ugr_table()
            except Error as e:
                d["ugr_table"], d["ugr_table_note"] = None, str(e)
        return d
