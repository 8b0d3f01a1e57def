"""The exercises of notebook 02 (notebooks/02_symbolic_model.ipynb): the feature Jacobian, the twist map, a derivation.

``chi-jacobian`` writes the Jacobian of the line feature with respect to the
midline points; ``twist-map`` the map T from the camera's twist to the
vehicle's (Eq. 9), and ``camera-twist`` its inverse. They are checked against
:mod:`vs_lib.model` on seeded random inputs. ``line-interaction`` (a
derivation) asks for the line's interaction matrix at the nominal image as a
SymPy expression, checked against the library's own derivation
(vs_lib/derivation/symbolic.py) symbolically and at seeded random points.
Importing this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from vs_lib import model
from vs_lib.model.camera import Camera
from vs_lib.model.features import line_feature, line_feature_jacobian
from vs_lib.teaching.exercises import Exercise, Wrong, _call, _compare, _rng, register


def _camera():
    return Camera.paper_sim()


def _eta_samples(rng, n=6):
    """Point pairs ``eta = (x1, y1, x2, y2)`` (normalized) on different rows, as in the notebook's check."""
    return [(np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.1, 0.4), rng.uniform(-0.6, 0.6),
                       rng.uniform(-0.5, -0.2)]),) for _ in range(n)]


def _clear_symbolic_caches():
    """Forget the cached symbolic derivation, so that an answer calling it runs (and is seen by) the forbidden hook.

    Only where it is loaded already (the notebook imported it): otherwise no cache is warm.
    """
    sym = sys.modules.get("vs_lib.derivation.symbolic")
    if sym is not None:
        sym.line_feature_jacobian.cache_clear()
        sym.image_jacobian.cache_clear()


def _check_chi_jacobian(fn):
    samples = _eta_samples(_rng("chi-jacobian"))

    def theta_held(e):            # the r row as if theta did not depend on eta: only its explicit part
        th = line_feature(e[:2], e[2:])[0]
        return np.vstack([line_feature_jacobian(e)[0], [math.sin(th), math.cos(th), 0.0, 0.0]])
    mistakes = [("the transpose", lambda e: line_feature_jacobian(e).T),
                ("the opposite sign", lambda e: -line_feature_jacobian(e)),
                ("r differentiated with theta held fixed (theta depends on eta too)", theta_held)]
    _clear_symbolic_caches()
    return _compare(fn, line_feature_jacobian, samples, ("eta",), mistakes=mistakes)


register(Exercise(
    "chi-jacobian", "02_symbolic_model", "line feature",
    "Write J_chi_eta(eta) -> (2, 4): the Jacobian of chi = (theta, r) with respect to eta = (x1, y1, x2, y2) "
    "(Eq. 7), by hand, with SymPy (differentiating the line feature yourself), or by central differences of "
    "your line_feature.",
    "rows are (theta, r), columns (x1, y1, x2, y2); differentiate theta = pi/2 + atan((x2 - x1)/(y2 - y1)) first, "
    "then r = x1 sin(theta) + y1 cos(theta), remembering that theta depends on all four coordinates too.",
    _check_chi_jacobian, points=2,
    forbidden=("vs_lib.model.features.line_feature_jacobian", "vs_lib.model._generated.line_feature_jacobian",
               "vs_lib.derivation.symbolic.line_feature_jacobian.__wrapped__")))


def _psi_samples(rng, n=5):
    return [(rng.uniform([-0.3, -0.3, -math.pi], [0.3, 0.3, math.pi]),) for _ in range(n)]


def _check_twist_map(fn):
    cam = _camera()
    samples = [(psi, cam) for (psi,) in _psi_samples(_rng("twist-map"))]
    mistakes = [("the T printed in the paper (R_WB missing from the upper-right block)",
                 lambda psi, c: model.twist_map_T_paper(psi, c)),
                ("the inverse map T^-1", lambda psi, c: model.camera_twist_from_nu(psi, c)),
                ("the transpose", lambda psi, c: model.twist_map_T(psi, c).T)]
    return _compare(fn, lambda psi, c: model.twist_map_T(psi, c), samples, ("psi", "camera"), mistakes=mistakes)


register(Exercise(
    "twist-map", "02_symbolic_model", "twist map",
    "Write T(psi, camera) -> (6, 6) with nu = T [v_c; omega_c], nu = [v_W; omega_B] (Eq. 9, corrected as in "
    "Section 5), for the camera centre p_C = p_B + R_WB t_BC.",
    "differentiate p_C with dR_WB/dt = R_WB [omega_B]x: the camera's world velocity is v_W + R_WB (omega_B x "
    "t_BC), and omega_B = R_BC omega_c; solve for v_W and omega_B. The upper-right block is "
    "R_WB [t_BC]x R_BC, not the printed [t_BC]x R_BC.",
    _check_twist_map, points=2,
    forbidden=("vs_lib.model.unified.twist_map_T", "vs_lib.model._generated.twist_map_T",
               "vs_lib.model.unified.camera_twist_from_nu", "vs_lib.model._generated.camera_twist_from_nu")))


def _check_camera_twist(fn):
    cam = _camera()
    rng = _rng("camera-twist")
    samples = [(psi, rng.normal(size=6), cam) for (psi,) in _psi_samples(rng)]
    ref = lambda psi, nu, c: model.camera_twist_from_nu(psi, c) @ nu  # noqa: E731

    def no_lever_arm(psi, nu, c):         # the library's map for a camera at the body origin
        return model.camera_twist_from_nu(psi, dataclasses.replace(c, t_BC=np.zeros(3))) @ nu
    mistakes = [("T nu instead of T^-1 nu", lambda psi, nu, c: model.twist_map_T(psi, c) @ nu),
                ("the lever arm t_BC left out", no_lever_arm),
                ("the T printed in the paper (its inverse)",
                 lambda psi, nu, c: np.linalg.solve(model.twist_map_T_paper(psi, c), nu))]
    return _compare(fn, ref, samples, ("psi", "nu", "camera"), mistakes=mistakes)


register(Exercise(
    "camera-twist", "02_symbolic_model", "twist map",
    "Write camera_twist(psi, nu, camera) -> (6,): the camera's twist [v_c; omega_c] in the camera frame for the "
    "vehicle's nu = [v_W; omega_B] (the inverse of Eq. 9, as derived in Section 5).",
    "invert T, or rotate: omega_c = R_BC^T omega_B and v_c = R_BC^T (R_WB^T v_W + omega_B x t_BC) "
    "(the lever-arm velocity is a body-frame vector).",
    _check_camera_twist, points=2,
    forbidden=("vs_lib.model.unified.camera_twist_from_nu", "vs_lib.model._generated.camera_twist_from_nu")))


# ------------------------------------------------------------- line-interaction (derive)
_LI_NAMES = ("y1", "y2", "z1", "z2")


def _line_interaction_library():
    """``J^chi_{C nu}`` (2, 6) at the upright line through the image centre, from the library's derivation."""
    # lazy: SymPy and the symbolic derivation take a second to import, and only this check needs them
    import sympy as sp
    # lazy: as sympy above
    from vs_lib.derivation import symbolic as sym
    J_chi_eta = sym.line_feature_jacobian().subs({sym.x1: 0, sym.x2: 0})
    L = sym.stacked_point_interaction(0, sym.y1, 0, sym.y2, sym.z1, sym.z2)
    return (J_chi_eta * L).applyfunc(sp.simplify), (sym.y1, sym.y2, sym.z1, sym.z2)


def _li_points(rng, n=8):
    """Rows and depths at which both matrices are evaluated: y1 on the centre half, y2 ahead, depths 1-4 m."""
    return np.column_stack([rng.uniform(-0.15, 0.25, n), rng.uniform(-0.6, -0.3, n),
                            rng.uniform(1.0, 4.0, n), rng.uniform(1.0, 4.0, n)])


def _as_matrix(out):
    # lazy: SymPy takes a second to import, and only the check of line-interaction needs it
    import sympy as sp
    try:
        M = sp.Matrix(out)
    except Exception as exc:  # noqa: BLE001 - whatever the answer returned, say what it was
        raise Wrong(f"return a SymPy Matrix (2, 6) of expressions in y1, y2, z1, z2; got {type(out).__name__} "
                    f"({str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}).") from None
    if not all(isinstance(e, sp.Expr) for e in M):
        raise Wrong("every entry must be a SymPy expression (or a number); got something else.")
    return M


def _li_values(M, syms, points):
    """``M`` evaluated at every row of ``points`` (n, 2, 6); nan where an entry does not evaluate."""
    # lazy: SymPy takes a second to import, and only the check of line-interaction needs it
    import sympy as sp
    f = sp.lambdify(syms, M, "numpy")
    with np.errstate(all="ignore"):
        vals = []
        for pt in points:
            try:
                vals.append(np.asarray(f(*pt), dtype=float).reshape(M.shape))
            except (TypeError, ValueError, ZeroDivisionError):
                vals.append(np.full(M.shape, np.nan))
    return np.array(vals)


def _entry_diagnosis(got, exp) -> str:
    """What a wrong entry is, from its values at the sample points: zero, the wrong sign, a constant factor."""
    if np.allclose(exp, 0.0, atol=1e-12):
        return "it should be zero"
    if np.allclose(got, 0.0, atol=1e-12):
        return "it is zero, but the entry is not"
    if np.allclose(got, -exp, rtol=1e-9, atol=1e-12):
        return "it has the wrong sign"
    ratio = got / exp
    if np.all(np.isfinite(ratio)) and np.allclose(ratio, ratio[0], rtol=1e-9):
        return f"it is off by a constant factor {ratio[0]:.6g}"
    return "it is a different function of y1, y2, z1, z2"


def _check_line_interaction(fn):
    # lazy: SymPy takes a second to import, and only the check of line-interaction needs it
    import sympy as sp
    ref, syms = _line_interaction_library()
    points = _li_points(_rng("line-interaction"))
    exp = _li_values(ref, syms, points)
    swaps = {"the depths z1 and z2 swapped (each depth belongs to the point on its own row)":
             ref.subs({syms[2]: syms[3], syms[3]: syms[2]}, simultaneous=True),
             "the opposite sign throughout (a world-fixed point moves opposite to the camera: "
             "P_dot = -v_c - omega_c x P)": -ref,
             "the rows (theta, r) swapped": ref[::-1, :]}
    swap_vals = {d: _li_values(M, syms, points) for d, M in swaps.items()}
    _clear_symbolic_caches()
    M = _as_matrix(_call(fn, *syms))
    if M.shape != (2, 6):
        tr = " (the transpose of the expected shape)" if M.shape == (6, 2) else ""
        raise Wrong(f"your matrix has shape {M.shape}, expected (2, 6): rows (theta, r), columns "
                    f"(v_c, omega_c){tr}.")
    by_name = {s.name: s for s in syms}
    M = M.xreplace({s: by_name[s.name] for s in M.free_symbols if s.name in by_name and s not in syms})
    extra = sorted(str(s) for s in M.free_symbols if s not in syms)
    if extra:
        hint = (" At the nominal image both points lie on the centre column, x1 = x2 = 0: substitute it."
                if {"x1", "x2"} & set(extra) else "")
        raise Wrong(f"your matrix contains the symbols {', '.join(extra)}, which the answer does not depend on: "
                    f"it is a function of y1, y2, z1, z2 only.{hint}")
    got = _li_values(M, syms, points)
    for desc, vals in swap_vals.items():
        if np.allclose(got, vals, rtol=1e-9, atol=1e-12) and not np.allclose(vals, exp, rtol=1e-9, atol=1e-12):
            raise Wrong(f"your matrix is the right one with {desc}.")
    proven = 0
    for i in range(2):
        for j in range(6):
            symbolic = sp.simplify(M[i, j] - ref[i, j]) == 0
            numeric = np.allclose(got[:, i, j], exp[:, i, j], rtol=1e-9, atol=1e-12)
            proven += symbolic
            if not (symbolic or numeric):
                k = int(np.argmax(~np.isclose(got[:, i, j], exp[:, i, j], rtol=1e-9, atol=1e-12)))
                where = ", ".join(f"{n} = {v:.4g}" for n, v in zip(_LI_NAMES, points[k]))
                raise Wrong(f"wrong in row {i + 1}, column {j + 1}: your entry {sp.sstr(M[i, j])} gives "
                            f"{got[k, i, j]:.6g}, expected {exp[k, i, j]:.6g} at {where}; "
                            f"{_entry_diagnosis(got[:, i, j], exp[:, i, j])}.")
    return (f"equals the library's derivation J^chi_eta J^eta_Cnu at the nominal image: {proven} of 12 entries "
            f"shown equal by sympy.simplify, all 12 at {len(points)} random points.")


register(Exercise(
    "line-interaction", "02_symbolic_model", "line feature",
    "Write J_line_nominal(y1, y2, z1, z2) -> a SymPy Matrix (2, 6): the line's interaction matrix "
    "J^chi_{C nu} = J^chi_eta J^eta_{C nu} (Eq. 7), with chi_dot = J^chi_{C nu} [v_c; omega_c], at the nominal "
    "image: the upright line through the image centre, its points eta1 = (0, y1), eta2 = (0, y2) at the "
    "depths z1, z2. Derive it by hand or with SymPy (the arguments are the symbols to use).",
    "the chain rule of Eq. (7): J^chi_eta (the line feature differentiated, then x1 = x2 = 0 substituted) times "
    "the two point interaction matrices of Section 2 stacked, each at x = 0 with its own row y and depth z. "
    "A check on your result: with z1 = z2 the v_c columns of the theta row vanish (a translation does not "
    "turn a line at a uniform depth).",
    _check_line_interaction, points=2, kind="derive",
    forbidden=("vs_lib.derivation.symbolic.line_feature_jacobian.__wrapped__",
               "vs_lib.derivation.symbolic.image_jacobian.__wrapped__",
               "vs_lib.model.features.line_feature_jacobian", "vs_lib.model._generated.line_feature_jacobian")))
