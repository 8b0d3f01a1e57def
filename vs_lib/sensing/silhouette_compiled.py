"""The silhouette on the feature rows of one pose as one compiled C call (same floats as the NumPy reference).

:func:`silhouette_on_rows_compiled` computes what
:func:`vs_lib.sensing.silhouette.silhouette_on_rows` computes (the edges of a
piecewise-straight pipe where they cross the image rows, and their depths)
in one C function, built on first use by the system's C compiler
(:func:`vs_lib.model.compile_cache.compiled_source`, cached on disk, with
``-ffp-contract=off``; about 1.5 s once per machine) and called through
``ctypes`` on buffers bound once: about 20 us a call with its Python
wrapper (38 pieces in view; about 8 us of it in C), where the NumPy
reference (about 60 array operations on arrays of a few dozen floats)
takes 0.5 to 1 ms. The pieces outside every row's window (never valid in
the reference's step 2) are skipped before their contour generators are
built. :func:`vs_lib.sensing.silhouette.observe_pipeline`,
and so the simulator at each camera capture, uses it; the NumPy function
stays the readable reference and the path without a compiler, and
``tests/test_silhouette_compiled.py`` holds the two equal to the bit.

**Same floats.** The C code is the reference's expressions in its order:
the sums of three terms as ``np.sum`` forms them, ``(s0 + s1) + s2``; the
cross product as written there; ``np.argmin``/``np.argmax``'s first index of
equal values; the median as :func:`~vs_lib.sensing.silhouette._median`. The
products with ``R_WC`` go through BLAS in NumPy (``(n, 3) @ (3, 3)``), whose
kernels here form each product as a chain of fused multiply-adds or as plain
products and sums, depending on the CPU and on the product: NumPy hands a
one-row product (one piece in view) to ``gemv`` and a taller one to
``gemm`` (on an AMD EPYC in December 2026 the first summed plainly and the
second chained fmas; on the Intel machine before, both chained). The C code
forms each product either way, and :func:`load` picks at the first call,
for one-row and for taller products separately, the form that reproduces
NumPy's ``@`` on probe data (signed zeros included). If neither does, or there is
no compiler, the compiled path is off (:func:`silhouette_on_rows_compiled`
returns None) and the caller uses the reference. On inputs the C code
does not take (non-finite values, a piece of zero length, no pieces) it
also returns None, so the reference gives its own answer or error.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import threading

import numpy as np

from vs_lib.model.compile_cache import DEFAULT_FLAGS, compiled_source

#: Compiler flags: no contraction into fused multiply-adds (only the explicit ``fma`` calls fuse).
FLAGS = (*DEFAULT_FLAGS, "-ffp-contract=off", "-fno-fast-math")

#: How the C code forms a product with ``R_WC``: as NumPy's BLAS does (:func:`load` picks).
PRODUCT_MODES = {"fma": 1, "plain": 2}

SOURCE = r"""
#include <math.h>
#include <stdlib.h>

/* With GCC on x86-64, a clone for CPUs with FMA (fma() one instruction instead of a call into libm),
   picked when the library loads; the same roundings either way (fma is exact-then-round). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define CLONES __attribute__((target_clones("fma", "default")))
#else
#define CLONES
#endif

/* Row j of v (3,) @ R (3, 3, row-major): BLAS's accumulator (from 0) written back onto a zeroed C. */
static inline double prod(const double *v, const double *R, int j, int mode) {
    double acc;
    if (mode == 1) acc = fma(v[2], R[6 + j], fma(v[1], R[3 + j], fma(v[0], R[j], 0.0)));
    else acc = (v[0] * R[j] + v[1] * R[3 + j]) + v[2] * R[6 + j];
    return 0.0 + acc;
}

CLONES void probe_product(int n, const double *X, const double *R, int mode, double *out) {
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 3; j++) out[3 * i + j] = prod(X + 3 * i, R, j, mode);
}

static int cmp_double(const void *x, const void *y) {
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

/* Row crossing of the segment A -> B (camera frame) with row y: t, P_x(t), P_z(t). */
static inline void crossing(const double *A, const double *B, double y, double *t, double *px, double *pz) {
    double dx = B[0] - A[0], dy = B[1] - A[1], dz = B[2] - A[2];
    double num = -(A[1] - y * A[2]);
    double den = dy - y * dz;
    *t = num / den;
    *px = A[0] + *t * dx;
    *pz = A[2] + *t * dz;
}

/* 0: done (xs, zs filled, (2, Y) row-major); 1: inputs it does not take; 2: no memory. */
CLONES int silhouette_rows(int P, const double *a, const double *b, const double *p, const double *R,
                    double radius, double radius_sq, double r_out, int Y, const double *ys, int mode,
                    double *xs, double *zs) {
    if (P < 1 || Y < 1) return 1;
    for (int k = 0; k < 3; k++) if (!isfinite(p[k])) return 1;
    for (int k = 0; k < 9; k++) if (!isfinite(R[k])) return 1;
    for (int k = 0; k < Y; k++) if (!isfinite(ys[k])) return 1;
    for (int k = 0; k < 2 * Y; k++) { xs[k] = NAN; zs[k] = NAN; }
    int n_piece = 8;   /* per piece: length, the offsets of side 0 (3) and side 1 (3), outside */
    double *buf = malloc(sizeof(double) * ((size_t)P * n_piece + (size_t)Y * 2 * P * 3 + P + 2 * (size_t)Y * 2 * P));
    int *flags = malloc(sizeof(int) * ((size_t)2 * P * Y * 2 + Y * 2));
    if (!buf || !flags) { free(buf); free(flags); return 2; }
    double *pc = buf;                                  /* [i][8] */
    double *cr = buf + (size_t)P * n_piece;            /* [s][i][row][3]: t, px, pz */
    double *srt = cr + (size_t)Y * 2 * P * 3;          /* P */
    double *xc = srt + P;                              /* [s][i][row] x_cross */
    double *zc = xc + (size_t)2 * P * Y;               /* z_cross */
    int *valid = flags, *ok = flags + 2 * P * Y, *best = flags + 4 * P * Y, *hit = best + Y;
    int ret = 0, any_hit = 0;
    for (int i = 0; i < P; i++) {
        const double *ai = a + 3 * i, *bi = b + 3 * i;
        double *q = pc + n_piece * i;
        double d[3], w[3], wp[3];
        for (int k = 0; k < 3; k++) {
            if (!isfinite(ai[k]) || !isfinite(bi[k])) { ret = 1; goto done; }
            d[k] = bi[k] - ai[k];
        }
        double length = sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2]);
        if (!(length > 0.0) || !isfinite(length)) { ret = 1; goto done; }
        for (int k = 0; k < 3; k++) { d[k] = d[k] / length; w[k] = p[k] - ai[k]; }
        double wd = (w[0] * d[0] + w[1] * d[1]) + w[2] * d[2];
        for (int k = 0; k < 3; k++) wp[k] = w[k] - wd * d[k];
        double dist = sqrt((wp[0] * wp[0] + wp[1] * wp[1]) + wp[2] * wp[2]);
        int outside = dist > r_out;
        if (!outside) dist = INFINITY;
        double e1[3], e2[3];
        for (int k = 0; k < 3; k++) e1[k] = wp[k] / dist;
        e2[0] = d[1] * e1[2] - d[2] * e1[1];
        e2[1] = d[2] * e1[0] - d[0] * e1[2];
        e2[2] = d[0] * e1[1] - d[1] * e1[0];
        double along = radius_sq / dist;
        double q2 = radius / dist;
        double c = 1.0 - q2 * q2;
        if (c < 0.0) c = 0.0;
        if (c > 1.0) c = 1.0;
        double across = radius * sqrt(c);
        q[0] = length;
        q[7] = outside;
        for (int k = 0; k < 3; k++) {
            double ae1 = along * e1[k], ce2 = across * e2[k];
            q[1 + k] = ae1 + ce2;      /* off, side 0 (sign +1) */
            q[4 + k] = ae1 - ce2;      /* off, side 1 (sign -1) */
        }
        srt[i] = length;
    }
    /* 1. Per row, the piece whose axis crosses it nearest to the camera. */
    double *bestval = zc;     /* scratch (Y <= 2 P Y) before z_cross is used */
    for (int r = 0; r < Y; r++) { best[r] = 0; bestval[r] = INFINITY; }
    for (int i = 0; i < P; i++) {
        const double *ai = a + 3 * i, *bi = b + 3 * i;
        double u[3], v[3], A[3], B[3];
        for (int k = 0; k < 3; k++) { u[k] = ai[k] - p[k]; v[k] = bi[k] - p[k]; }
        for (int j = 0; j < 3; j++) { A[j] = prod(u, R, j, mode); B[j] = prod(v, R, j, mode); }
        int outside = pc[n_piece * i + 7] != 0.0;
        for (int r = 0; r < Y; r++) {
            double t, px, pz;
            crossing(A, B, ys[r], &t, &px, &pz);
            double val = (t >= 0 && t <= 1 && pz > 1e-6 && outside && isfinite(t)) ? pz : INFINITY;
            if (val < bestval[r]) { bestval[r] = val; best[r] = i; }
        }
    }
    for (int r = 0; r < Y; r++) { hit[r] = isfinite(bestval[r]); any_hit |= hit[r]; }
    if (!any_hit) goto done;
    /* 2. The edges on the rows hit. */
    qsort(srt, P, sizeof(double), cmp_double);
    double seg_len = (P % 2) ? srt[P / 2] : (srt[P / 2 - 1] + srt[P / 2]) / 2;
    double window = ceil(2.5 * radius / (seg_len >= 1e-9 ? seg_len : 1e-9)) + 1.0;
    for (int s = 0; s < 2; s++) {
        for (int i = 0; i < P; i++) {
            int outside = pc[n_piece * i + 7] != 0.0, near = 0;
            for (int r = 0; r < Y; r++) near |= fabs((double)(i - best[r])) <= window;
            if (!near || !outside) {           /* not valid on any row: no crossing, never a gap's filler */
                for (int r = 0; r < Y; r++) {
                    size_t m = ((size_t)s * P + i) * Y + r;
                    valid[m] = ok[m] = 0;
                    xc[m] = zc[m] = NAN;
                }
                continue;
            }
            const double *ai = a + 3 * i, *bi = b + 3 * i, *off = pc + n_piece * i + 1 + 3 * s;
            double u[3], v[3], A[3], B[3];
            for (int k = 0; k < 3; k++) { u[k] = (ai[k] + off[k]) - p[k]; v[k] = (bi[k] + off[k]) - p[k]; }
            for (int j = 0; j < 3; j++) { A[j] = prod(u, R, j, mode); B[j] = prod(v, R, j, mode); }
            for (int r = 0; r < Y; r++) {
                size_t m = ((size_t)s * P + i) * Y + r;
                double *c3 = cr + 3 * m;
                crossing(A, B, ys[r], c3, c3 + 1, c3 + 2);
                double t = c3[0], pz = c3[2];
                int local = fabs((double)(i - best[r])) <= window;
                valid[m] = pz > 1e-6 && outside && isfinite(t) && local;
                ok[m] = valid[m] && t >= 0 && t <= 1;
                xc[m] = ok[m] ? c3[1] / pz : NAN;
                zc[m] = ok[m] ? pz : NAN;
            }
        }
        for (int r = 0; r < Y; r++) {
            if (!hit[r]) continue;
            int any_ok = 0;
            for (int i = 0; i < P && !any_ok; i++) any_ok = ok[((size_t)s * P + i) * Y + r];
            if (any_ok) continue;
            /* a gap at a bend: the generator that needs the shortest extension to reach the row */
            int arg = 0;
            double ext_min = INFINITY;
            for (int i = 0; i < P; i++) {
                size_t m = ((size_t)s * P + i) * Y + r;
                if (!valid[m]) continue;
                double t = cr[3 * m], e1 = -t, e2 = t - 1.0;
                double ext = (e1 >= e2 ? e1 : e2) * pc[n_piece * i];
                if (ext < ext_min) { ext_min = ext; arg = i; }
            }
            if (isfinite(ext_min)) {
                size_t m = ((size_t)s * P + arg) * Y + r;
                xc[m] = cr[3 * m + 1] / cr[3 * m + 2];
                zc[m] = cr[3 * m + 2];
            }
        }
    }
    /* Per row hit, the leftmost and the rightmost crossing (the first of equal ones). */
    for (int r = 0; r < Y; r++) {
        if (!hit[r]) continue;
        long lo = -1, hi = -1;
        double xlo = 0.0, xhi = 0.0;
        for (long k = 0; k < 2 * (long)P; k++) {
            double x = xc[k * Y + r];
            if (isfinite(x)) {
                if (lo < 0 || x < xlo) { lo = k; xlo = x; }
                if (hi < 0 || x > xhi) { hi = k; xhi = x; }
            }
        }
        if (lo >= 0) {
            xs[r] = xlo; zs[r] = zc[lo * Y + r];
            xs[Y + r] = xhi; zs[Y + r] = zc[hi * Y + r];
        }
    }
done:
    free(buf);
    free(flags);
    return ret;
}

/* The buffers bound once (bind): small = p (3), R (9, row-major), radius, radius^2, radius (1 + 1e-9),
   product mode, ys (Y); a, b (P, 3); out = x (2, Y) then depth (2, Y). */
static double *g_small, *g_a, *g_b, *g_out;

void bind(double *small, double *a, double *b, double *out) {
    g_small = small; g_a = a; g_b = b; g_out = out;
}

int silhouette_bound(int P, int Y) {
    if (!g_small || !g_a || !g_b || !g_out) return 1;
    return silhouette_rows(P, g_a, g_b, g_small, g_small + 3, g_small[12], g_small[13], g_small[14], Y,
                           g_small + 16, (int)g_small[15], g_out, g_out + 2 * Y);
}
"""

_STATE: dict = {}


def load():
    """The loaded library and the product modes, or None and why not (built and probed once per process).

    Returns
    -------
    (ctypes.CDLL or None, (int, int) or str)
        The library and the :data:`PRODUCT_MODES` values that reproduce NumPy's
        ``@`` here for a one-row and for a taller ``(n, 3) @ (3, 3)``, or None and
        the reason the compiled path is off.
    """
    if "lib" not in _STATE:
        _STATE["lib"], _STATE["how"] = _build_and_probe()
    return _STATE["lib"], _STATE["how"]


def _build_and_probe():
    path, how = compiled_source("vs_silhouette_rows", SOURCE, FLAGS)
    if path is None:
        return None, how
    try:
        lib = ctypes.CDLL(path)
    except OSError as exc:
        return None, f"fallback: the library does not load: {exc}"
    ptr, i32, f64 = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib.silhouette_rows.argtypes = [i32, ptr, ptr, ptr, ptr, f64, f64, f64, i32, ptr, i32, ptr, ptr]
    lib.silhouette_rows.restype = i32
    lib.probe_product.argtypes = [i32, ptr, ptr, i32, ptr]
    lib.probe_product.restype = None
    lib.bind.argtypes = [ptr, ptr, ptr, ptr]
    lib.bind.restype = None
    lib.silhouette_bound.argtypes = [i32, i32]
    lib.silhouette_bound.restype = i32
    rng = np.random.default_rng(20261217)
    R_zero, R_flip = np.zeros((3, 3)), -np.eye(3)
    zero = np.array([[-1.0, -1.0, -1.0], [0.0, -0.0, 0.0], [-0.0, -0.0, -0.0]])

    def probes(counts):
        """Random products of each row count, alone and stacked as the reference stacks them."""
        out = []
        for n in counts:
            for lead in ((), (2,), (2, 2)):      # (P, 3), (2, P, 3) and (side, 2, P, 3) @ (3, 3)
                for _ in range(4):
                    out.append((rng.normal(size=(*lead, n, 3)) * 10.0 ** rng.uniform(-3, 3, size=(*lead, n, 1)),
                                rng.normal(size=(3, 3))))
        return out

    # NumPy hands a one-row product to BLAS's gemv and a taller one to gemm, whose kernels may
    # form the sums differently (on an AMD EPYC in December 2026: plain sums and an fma chain)
    cases = {"(1, 3)": probes((1,)) + [(zero[i:i + 1], R) for i in range(3) for R in (R_zero, R_flip)],
             "(n, 3)": probes((2, 3, 7, 23, 64, 130)) + [(zero, R_zero), (zero, R_flip)]}
    modes = []
    for shape, cases_ in cases.items():
        mode = next((m for m in PRODUCT_MODES.values() if all(_probe_matches(lib, m, X, R) for X, R in cases_)), None)
        if mode is None:
            return None, f"fallback: NumPy's {shape} @ (3, 3) is neither an fma chain nor plain sums on this machine"
        modes.append(mode)
    return lib, tuple(modes)


def _probe_matches(lib, mode: int, X: np.ndarray, R: np.ndarray) -> bool:
    """Whether the C product of ``mode`` gives NumPy's ``X @ R`` (X (..., n, 3)) to the bit, signed zeros included."""
    R = np.ascontiguousarray(R)
    expected = np.ascontiguousarray((X @ R).reshape(-1, 3))
    rows = np.ascontiguousarray(X.reshape(-1, 3))
    out = np.empty_like(rows)
    lib.probe_product(rows.shape[0], rows.ctypes.data, R.ctypes.data, mode, out.ctypes.data)
    return np.array_equal(expected.view(np.int64), out.view(np.int64))


def silhouette_on_rows_compiled(p_WC: np.ndarray, R_WC: np.ndarray, a, b, radius: float, ys):
    """:func:`~vs_lib.sensing.silhouette.silhouette_on_rows` from the camera pose, compiled; None if not available.

    Parameters
    ----------
    p_WC : ndarray (3,)
        Camera centre in W, m (``Camera.pose_in_world``).
    R_WC : ndarray (3, 3)
        Camera attitude (camera-to-world rotation).
    a, b : ndarray (P, 3)
        Start and end points of the axis pieces in W, m.
    radius : float
        Pipe radius, m.
    ys : array_like (Y,)
        Rows, normalized ``y``.

    Returns
    -------
    (x, depth) or None
        ``x`` (2, Y): normalized ``x`` of the two edges on each row (NaN where
        none), ``x[0] <= x[1]``; ``depth`` (2, Y): their camera depths, m (NaN
        where none). None when the compiled path is off (:func:`load`) or does
        not take these inputs (then the reference gives the answer).
    """
    lib, modes = load()
    if lib is None:
        return None
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ys = np.asarray(ys, dtype=float)
    ys = ys if ys.ndim else ys.reshape(1)
    p_WC = np.asarray(p_WC, dtype=float)
    R_WC = np.asarray(R_WC, dtype=float)
    if (a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape or p_WC.shape != (3,) or R_WC.shape != (3, 3)
            or ys.ndim != 1):
        return None
    radius = float(radius)
    if not (math.isfinite(radius) and radius > 0):
        return None
    n_pieces, n_rows = a.shape[0], ys.size
    with _LOCK:                  # one set of bound buffers per process (ctypes lets go of the GIL in the call)
        buf = _buffers(lib, n_pieces, n_rows)
        small = buf.small
        buf.p[...] = p_WC
        buf.R[...] = R_WC
        small[12] = radius
        small[13] = radius**2
        small[14] = radius * (1 + 1e-9)
        small[15] = modes[0] if n_pieces == 1 else modes[1]      # the reference's gemv or gemm
        small[16:16 + n_rows] = ys
        buf.a[:n_pieces] = a
        buf.b[:n_pieces] = b
        if lib.silhouette_bound(n_pieces, n_rows) != 0:
            return None
        out = buf.out[:4 * n_rows].reshape(2, 2, n_rows).copy()      # the buffer is reused
    return out[0], out[1]


_LOCK = threading.Lock()


@dataclasses.dataclass
class _Buffers:
    """The arrays bound to the C code (``bind``), for up to ``n_pieces`` pieces and ``n_rows`` rows."""

    n_pieces: int
    n_rows: int
    small: np.ndarray
    p: np.ndarray
    R: np.ndarray
    a: np.ndarray
    b: np.ndarray
    out: np.ndarray


def _buffers(lib, n_pieces: int, n_rows: int) -> _Buffers:
    """The bound buffers, grown (and bound again) when a call needs more pieces or rows."""
    buf = _STATE.get("buffers")
    if buf is None or buf.n_pieces < n_pieces or buf.n_rows < n_rows:
        n_pieces = max(n_pieces, 64, buf.n_pieces if buf else 0)
        n_rows = max(n_rows, 2, buf.n_rows if buf else 0)
        small = np.zeros(16 + n_rows)
        buf = _Buffers(n_pieces=n_pieces, n_rows=n_rows, small=small, p=small[0:3], R=small[3:12].reshape(3, 3),
                       a=np.zeros((n_pieces, 3)), b=np.zeros((n_pieces, 3)), out=np.zeros(4 * n_rows))
        lib.bind(small.ctypes.data, buf.a.ctypes.data, buf.b.ctypes.data, buf.out.ctypes.data)
        _STATE["buffers"] = buf
    return buf
