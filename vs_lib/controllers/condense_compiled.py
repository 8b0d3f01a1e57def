"""The condensing of the bounded real-time-iteration QP as one compiled C call.

:func:`vs_lib.controllers.qp_riccati.condense` eliminates the state steps of the
Gauss-Newton QP (``dx = Gamma du + xi``) and leaves the dense box-constrained QP in
the ``N nu`` inputs. Written with NumPy it is about 5 N small matrix products, each a
few microseconds of call overhead for a few hundred flops, so it took most of an
update with an input bound active (0.68 ms of about 1 ms on the hard start of
``benchmarks/mpc_speed.py``, December 2026). :class:`Condenser` does the same recursion
in a hand-written C function, built on first use by the system's C compiler
(:func:`vs_lib.model.compile_cache.compiled_source`, cached on disk, about 0.3 s once
per machine) and called through ``ctypes`` with every array bound once: 0.10 ms a call
there, the bounded update 0.46 ms in all.

The C code follows the NumPy reference's recursion step by step (the same products
in the same block order) but sums each product in its own loop order, where NumPy's
BLAS uses its own; the two agree to rounding (``tests/test_condense_compiled.py``
holds them within 1e-12 relative on real and random QPs), and the bounded QP's
answer is accepted on its KKT residual either way
(:meth:`vs_lib.controllers.qp_riccati.BoxQpSolver.solve`). Without a compiler, or
when the library does not load, :meth:`Condenser.condense` runs the NumPy
reference.

Array layouts are those of the RTI function's outputs (:data:`qp_riccati.BLOCKS`,
column-major ``(rows, N cols)`` blocks side by side), ``H`` column-major ``(N nu, N
nu)`` (the QP solver's own array), ``Gamma`` row-major ``((N + 1) nx, N nu)``.
"""

from __future__ import annotations

import ctypes

import numpy as np

from vs_lib.controllers.qp_riccati import BLOCKS, condense
from vs_lib.model import compile_cache

#: Compiler flags: no contraction into fused multiply-adds, so every CPU gives the same floats.
FLAGS = (*compile_cache.DEFAULT_FLAGS, "-ffp-contract=off")

SOURCE = r"""
#include <string.h>

/* The pointers of one condensing problem, bound once (see Condenser). Blocks column-major, side by side:
   A, Q (nx, N nx); B (nx, N nu); c, q (nx, N); S (nu, N nx); R (nu, N nu); s (nu, N); QN (nx, nx); qN (nx).
   Outputs: H (nU, nU) column-major, g (nU), Gam ((N+1) nx, nU) row-major, xi ((N+1) nx).
   Work: M, Mn (nx, nU) row-major; m, mn (nx). */
typedef struct {
    const double *A, *B, *c, *Q, *S, *R, *q, *s, *QN, *qN, *dx0;
    double *H, *g, *Gam, *xi, *M, *Mn, *m, *mn;
} problem_t;

int condense(int nx, int nu, int N, const problem_t *p) {
    const int nU = N * nu;
    double *Gam = p->Gam, *xi = p->xi, *M = p->M, *Mn = p->Mn, *m = p->m, *mn = p->mn;
    memset(Gam, 0, sizeof(double) * (size_t)(N + 1) * nx * nU);
    memcpy(xi, p->dx0, sizeof(double) * nx);
    /* forward: Gamma_{k+1} = A_k Gamma_k + [0 .. B_k .. 0], xi_{k+1} = A_k xi_k + c_k */
    for (int k = 0; k < N; ++k) {
        const double *Ak = p->A + (size_t)k * nx * nx, *Bk = p->B + (size_t)k * nu * nx;
        const double *G0 = Gam + (size_t)k * nx * nU, *x0 = xi + k * nx;
        double *G1 = Gam + (size_t)(k + 1) * nx * nU, *x1 = xi + (k + 1) * nx;
        for (int i = 0; i < nx; ++i) {
            double *row = G1 + (size_t)i * nU;
            double acc = 0.0;
            for (int j = 0; j < nx; ++j) {
                const double a = Ak[j * nx + i];
                if (a == 0.0) continue;
                const double *src = G0 + (size_t)j * nU;
                for (int col = 0; col < k * nu; ++col) row[col] += a * src[col];
                acc += a * x0[j];
            }
            for (int j = 0; j < nu; ++j) row[k * nu + j] = Bk[j * nx + i];
            x1[i] = acc + p->c[k * nx + i];
        }
    }
    /* M_{N-1} = Q_N Gamma_N, m = Q_N xi_N + q_N */
    const double *GN = Gam + (size_t)N * nx * nU, *xN = xi + N * nx;
    for (int i = 0; i < nx; ++i) {
        double *row = M + (size_t)i * nU;
        double acc = 0.0;
        for (int col = 0; col < nU; ++col) row[col] = 0.0;
        for (int j = 0; j < nx; ++j) {
            const double a = p->QN[j * nx + i];
            if (a == 0.0) continue;
            const double *src = GN + (size_t)j * nU;
            for (int col = 0; col < nU; ++col) row[col] += a * src[col];
            acc += a * xN[j];
        }
        m[i] = acc + p->qN[i];
    }
    /* backward: block row i of H, and g_i; then M_{i-1} = Q_i Gamma_i + A_i^T M_i, m likewise */
    for (int i = N - 1; i >= 0; --i) {
        const double *Bi = p->B + (size_t)i * nu * nx, *Si = p->S + (size_t)i * nx * nu;
        const double *Ri = p->R + (size_t)i * nu * nu, *Gi = Gam + (size_t)i * nx * nU, *xii = xi + i * nx;
        const int left = (i + 1) * nu;
        for (int a = 0; a < nu; ++a) {          /* row a of block row i: B_i^T M_i + [S_i Gamma_i, R_i] */
            const int r = i * nu + a;
            for (int col = 0; col < left; ++col) {
                double v = 0.0;
                for (int j = 0; j < nx; ++j) v += Bi[a * nx + j] * M[(size_t)j * nU + col];
                if (col < i * nu) {
                    double w = 0.0;
                    for (int j = 0; j < nx; ++j) w += Si[j * nu + a] * Gi[(size_t)j * nU + col];
                    v += w;
                } else {
                    v += Ri[(col - i * nu) * nu + a];
                }
                p->H[(size_t)col * nU + r] = v;      /* H[r, col] */
            }
            double gs = 0.0, gb = 0.0;
            for (int j = 0; j < nx; ++j) { gs += Si[j * nu + a] * xii[j]; gb += Bi[a * nx + j] * m[j]; }
            p->g[r] = p->s[i * nu + a] + gs + gb;
        }
        for (int a = 0; a < nu; ++a) {          /* mirrored left of the diagonal block; the block itself averaged */
            const int r = i * nu + a;
            for (int col = 0; col < i * nu; ++col) p->H[(size_t)r * nU + col] = p->H[(size_t)col * nU + r];
            for (int b = a + 1; b < nu; ++b) {
                const int c2 = i * nu + b;
                const double v = 0.5 * (p->H[(size_t)c2 * nU + r] + p->H[(size_t)r * nU + c2]);
                p->H[(size_t)c2 * nU + r] = v;
                p->H[(size_t)r * nU + c2] = v;
            }
        }
        if (i > 0) {
            const double *Qi = p->Q + (size_t)i * nx * nx, *Ai = p->A + (size_t)i * nx * nx;
            const int cols = i * nu;          /* the next block row reads M's first i nu columns only */
            for (int r = 0; r < nx; ++r) {
                double *row = Mn + (size_t)r * nU;
                double acc = 0.0;
                for (int col = 0; col < cols; ++col) row[col] = 0.0;
                for (int j = 0; j < nx; ++j) {
                    const double qa = Qi[j * nx + r], aa = Ai[r * nx + j];     /* Q_i[r, j], A_i^T[r, j] */
                    const double *gsrc = Gi + (size_t)j * nU, *msrc = M + (size_t)j * nU;
                    if (qa != 0.0) { for (int col = 0; col < cols; ++col) row[col] += qa * gsrc[col]; acc += qa * xii[j]; }
                    if (aa != 0.0) { for (int col = 0; col < cols; ++col) row[col] += aa * msrc[col]; }
                }
                double am = 0.0;
                for (int j = 0; j < nx; ++j) am += Ai[r * nx + j] * m[j];
                mn[r] = acc + p->q[i * nx + r] + am;
            }
            double *t = M; M = Mn; Mn = t;
            t = m; m = mn; mn = t;
        }
    }
    /* every output finite: 1, else 0 (the caller then reports non-finite QP data) */
    for (int k = 0; k < nU * nU; ++k) if (!(p->H[k] - p->H[k] == 0.0)) return 0;
    for (int k = 0; k < nU; ++k) if (!(p->g[k] - p->g[k] == 0.0)) return 0;
    for (int k = 0; k < (N + 1) * nx; ++k) if (!(xi[k] - xi[k] == 0.0)) return 0;
    for (int k = 0; k < (N + 1) * nx * nU; ++k) if (!(Gam[k] - Gam[k] == 0.0)) return 0;
    return 1;
}
"""

#: The problem struct's pointer fields, in the C struct's order.
_FIELDS = ("A", "B", "c", "Q", "S", "R", "q", "s", "Q_N", "q_N", "dx0", "H", "g", "Gamma", "xi", "M", "Mn", "m", "mn")

#: The loaded library (or None) and how, per C compiler (``find_compiler()``'s answer when it was asked).
_LIBRARY: dict = {}


def load():
    """The loaded condensing library, or None and why not (built once per process and compiler, cached on disk).

    Keyed by the compiler :func:`vs_lib.model.compile_cache.find_compiler` names now, so
    a process that had no compiler when it first asked (``CC`` unset, or a test that
    hides it) builds the library once one is there.
    """
    cc = compile_cache.find_compiler()
    if cc not in _LIBRARY:
        path, how = compile_cache.compiled_source("vs_condense", SOURCE, FLAGS)
        lib = None
        if path is not None:
            try:
                lib = ctypes.CDLL(path)
                lib.condense.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
                lib.condense.restype = ctypes.c_int
            except OSError as exc:
                lib, how = None, f"fallback: the library does not load: {exc}"
        _LIBRARY[cc] = (lib, how)
    return _LIBRARY[cc]


class _Problem(ctypes.Structure):
    _fields_ = [(name, ctypes.c_void_p) for name in _FIELDS]


class Condenser:
    """The condensed box QP of one OCP's bounded step, compiled where a C compiler works.

    Binds the RTI function's block outputs and the QP solver's ``H`` and ``g`` once;
    :meth:`condense` then fills ``H``, ``g`` and returns ``(Gamma, xi)`` like
    :func:`vs_lib.controllers.qp_riccati.condense`.

    Parameters
    ----------
    blocks : dict
        The RTI function's output arrays (every name of :data:`qp_riccati.BLOCKS`),
        dense, in the layout :func:`vs_lib.controllers.qp_riccati.build_rti_functions` gives.
    nx, nu, N : int
        State and input dimensions, horizon.
    H : ndarray (N nu, N nu), column-major
        The QP solver's Hessian array, written.
    g : ndarray (N nu,)
        The QP solver's gradient array, written.
    compile_ : bool
        Use the compiled C function (when it builds); False: the NumPy reference.

    Attributes
    ----------
    backend : str
        ``"compiled"`` / ``"cached"`` (the C function), or ``"numpy"`` / ``"fallback: ..."`` (the reference).
    """

    def __init__(self, blocks: dict, nx: int, nu: int, N: int, H: np.ndarray, g: np.ndarray, compile_: bool = True):
        self.nx, self.nu, self.N = nx, nu, N
        self._blocks, self._H, self._g = blocks, H, g
        n_u = N * nu
        self.dx0 = np.zeros(nx)
        self._lib, self.backend = load() if compile_ else (None, "numpy")
        if self._lib is None:
            return
        arrays = {name: blocks[name] for name in BLOCKS}
        arrays.update(dx0=self.dx0, H=H, g=g, Gamma=np.zeros(((N + 1) * nx, n_u)), xi=np.zeros((N + 1) * nx),
                      M=np.zeros((nx, n_u)), Mn=np.zeros((nx, n_u)), m=np.zeros(nx), mn=np.zeros(nx))
        for name, arr in arrays.items():
            column_major = name in BLOCKS or name == "H"
            if arr.dtype != np.float64 or not (arr.flags.f_contiguous if column_major else arr.flags.c_contiguous):
                raise ValueError(f"Condenser: array {name} must be float64 and {'column' if column_major else 'row'}-major")
        self._arrays = arrays                       # kept alive: the struct holds their addresses
        self._problem = _Problem(*(arr.ctypes.data for arr in (arrays[n] for n in _FIELDS)))
        self._problem_ref = ctypes.byref(self._problem)

    def condense(self, dx0: np.ndarray):
        """Fill ``H`` and ``g`` for the initial step ``dx0`` (nx,); ``(Gamma ((N+1) nx, N nu), xi ((N+1) nx,))``.

        Returns None when the condensed data are not finite (the caller reports it).
        The returned arrays are this object's own, overwritten by the next call.
        """
        if self._lib is None:
            if not all(np.isfinite(self._blocks[k]).all() for k in BLOCKS):
                return None
            return condense(self._blocks, dx0, self.nx, self.nu, self.N, self._H, self._g)
        self.dx0[:] = dx0
        if not self._lib.condense(self.nx, self.nu, self.N, self._problem_ref):
            return None
        return self._arrays["Gamma"], self._arrays["xi"]
