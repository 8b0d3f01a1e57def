"""The extended-state Kalman filter (ESKF, Eq. 15) and image-feature prediction (Eq. 16-17).

Extended state ``x_bar = [chi; v_W; d]`` (10,): the line feature (2), the
world-frame velocity (3) and the lumped disturbance on those five channels
(5). Measurement ``y = [chi; v_W]`` (5,), ``C_bar = [I5 0]``.

Layers:

* :func:`eskf_step`: one step of Eq. (15), a pure function in predictor form
  (the estimate at ``k+1`` from the measurement at ``k``). It is the readable,
  textbook version (the teaching notebooks use it) and the reference the
  stateful filter is tested against; :func:`filtered_estimate` is the same
  for the filtered estimate at ``k`` that the predictor form propagates.
* :class:`FeaturePredictor`: Eq. (16): between camera frames the feature is
  propagated open loop by ``T_s J_k nu_k`` with ``J_k`` frozen at the last
  reliable frame; a reliable frame resets it.
* :class:`ESKF`: the stateful filter on top. Each step it builds ``A_bar``,
  ``B_bar`` and ``c`` of Eq. (14) (``J`` from the current features and depths,
  ``R_WB`` from the attitude), switches ``R_k`` between ``R0`` and ``R1``
  (Eq. 17), gates outliers by their innovation, and keeps the gain, the
  innovation and its NIS.

:meth:`ESKF.step` is the fast path of the same Eq. (14)-(15): the whole step
(``J``, ``A_bar``, ``B_bar``, ``c_bar`` and Eq. 15) is one CasADi function,
compiled to C when there is a compiler, called on arrays allocated once per
filter (``vs_lib/estimation/eskf_function.py``); ``P_filt`` and the NIS are
worked out only when read. ``benchmarks/eskf_speed.py`` measures it against the
readable functions and ``tests/test_eskf_fast.py`` checks it against
:func:`eskf_step`, :func:`filtered_estimate`, :func:`vs_lib.model.image_jacobian`
and :func:`vs_lib.model.eskf_matrices` (to 1e-12 of each array's largest entry,
covariances included, also on a replayed closed-loop mission). A change to
Eq. (14) or (15) goes into both.

:class:`ESKFParams` and the named tunings are defined in
``vs_lib/estimation/params.py`` (and imported from here), the generated model
on Python floats in ``vs_lib/estimation/floatmodel.py``.

Gravity: ``c = [ts G g_z; 0]`` with ``g_z = -9.81`` (the paper's ``+G g`` with
``G = e5`` is only right with the signed component, see notebook 02).
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import validation as check
from vs_lib.estimation import eskf_function as F
from vs_lib.estimation.floatmodel import FLOATS, ImageJacobian
# ESKFParams and the tunings live in params.py; this module is where the filter is imported from
from vs_lib.estimation.params import (GATE_CHI2_2DOF_999, TUNING_AS_PRINTED, TUNING_AUTHORS,  # noqa: F401
                                      TUNING_STEP_SCALED, TUNINGS, ESKFParams, tuning)
from vs_lib.model import _generated as gen
from vs_lib.model import state as S
from vs_lib.model.features import points_from_chi
from vs_lib.model.unified import GRAVITY

NX_BAR = 10      # [chi (2); v (3); d (5)]
NY = 5           # [chi (2); v (3)]
C_BAR = np.hstack([np.eye(NY), np.zeros((NY, NY))])
#: Blocks of ``x_bar`` (10,) and ``y`` (5,): ``chi`` and ``v_W`` sit where the unified state has them.
CHI, V = S.CHI, S.V
Y = slice(0, NY)             # the measured part [chi; v_W] (what C_BAR picks)
D = slice(NY, NX_BAR)        # the lumped disturbance d
#: ``J`` is written through the estimated ``chi`` at ``theta`` clipped to [margin, pi - margin], rad.
THETA_MARGIN = 1e-3
#: Column of ``R_WB`` that is the body z axis (the thrust direction) in W.
BODY_Z = 2


def nis_2x2(e0: float, e1: float, s00: float, s01: float, s10: float, s11: float) -> float:
    """``e^T S^-1 e`` of a 2-vector ``e = (e0, e1)`` and a 2x2 matrix ``S = [[s00, s01], [s10, s11]]``.

    The NIS of a 2-dof innovation (the gates on ``chi``), by Cramer's rule on
    Python floats: for a 2x2 matrix several times faster than
    ``numpy.linalg.solve``, and the same number to round-off.

    Raises
    ------
    numpy.linalg.LinAlgError
        When ``det S = 0`` (as ``numpy.linalg.solve`` does for a singular matrix).
    """
    det = s00 * s11 - s01 * s10
    if det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    return (e0 * (s11 * e0 - s01 * e1) + e1 * (s00 * e1 - s10 * e0)) / det


def q_matrices(q, S_k):
    """``Q1 = blkdiag(0, 4 Q_k)``, ``Q2 = blkdiag(S_k, 0)``, ``Q_k = 5 diag(q)`` (Eq. 15), each (10, 10)."""
    q = check.diagonal("", "q", q, 5, what="bounds on E(D_i^2)")
    S_k = check.psd_matrix("", "S_k", S_k, 5)
    Q1 = np.zeros((NX_BAR, NX_BAR))
    Q1[5:, 5:] = 4.0 * 5.0 * np.diag(q)
    Q2 = np.zeros((NX_BAR, NX_BAR))
    Q2[:5, :5] = S_k
    return Q1, Q2


def alpha_from(Q1, P0) -> float:
    """``alpha = sqrt(tr Q1_0 / tr P0)`` (Eq. 15)."""
    return math.sqrt(float(np.trace(Q1)) / float(np.trace(P0)))


def _disturbance_term(Q1, alpha: float, variant: str) -> np.ndarray:
    """The disturbance-change term of the covariance recursion (Eq. 15), (10, 10).

    ``Q1`` for ``variant="paper"``; ``(1 + 1/alpha) Q1`` for ``"bai"`` (``Q1``
    when ``alpha = 0``). Any other ``variant`` raises ``ValueError``.
    """
    if variant == "paper":
        return Q1
    if variant == "bai":
        return (1.0 + 1.0 / alpha) * Q1 if alpha > 0 else Q1
    raise ValueError(f"variant must be 'paper' or 'bai', got {variant!r}")


def eskf_step(x_hat, P, y, u, A, B, c, R, Q1, Q2, alpha, variant: str = "paper"):
    """One step of the ESKF recursion, Eq. (15), in predictor form.

    ``K = -A P C^T (C P C^T + R / (1 + alpha))^-1``,
    ``x_hat+ = A x_hat + B u + c - K (y - C x_hat)`` (``D_hat = 0``),
    ``P+ = (1 + alpha) (A + K C) P (A + K C)^T + K R K^T + Q1 + Q2``, with
    ``C = [I5 0]``. The covariance update is the Joseph form, which stays
    symmetric positive definite for any gain.

    Parameters
    ----------
    x_hat : ndarray (10,)
        Estimate ``[chi; v_W; d_hat]`` at step k (given measurements up to k-1).
    P : ndarray (10, 10)
        Its covariance bound.
    y : ndarray (5,)
        Measurement ``[chi; v_W]`` at step k.
    u : ndarray (4,)
        Input ``[wx, wy, wz, c]`` at step k.
    A, B, c : ndarray (10, 10), (10, 4), (10,)
        ``A_bar``, ``B_bar`` and the constant (gravity) term of Eq. (14).
    R : ndarray (5, 5)
        Measurement noise covariance ``R_k``.
    Q1, Q2 : ndarray (10, 10)
        Disturbance-change and process-noise terms.
    alpha : float
        Inflation ``alpha >= 0``.
    variant : {"paper", "bai"}
        ``"paper"``: Eq. (15) as printed. ``"bai"``: the disturbance term
        carries the factor ``(1 + 1/alpha)`` of the bound
        ``(a + b)(a + b)^T <= (1 + alpha) a a^T + (1 + 1/alpha) b b^T``
        (Bai et al. 2018; the authors' code), i.e. ``Q1`` becomes
        ``(1 + 1/alpha) Q1``.

    Returns
    -------
    x_hat_next : ndarray (10,)
    P_next : ndarray (10, 10)
    K : ndarray (10, 5)

    Raises
    ------
    ValueError
        Naming the argument, what it must be and what it was: a wrong shape, a
        non-finite entry, ``P`` not symmetric positive semi-definite, ``R``
        not symmetric positive definite, ``alpha`` not a finite number >= 0,
        an unknown ``variant``. (The stateful :class:`ESKF` checks its
        parameters once and steps with its own fast path, tested against
        this function.)
    """
    f = "eskf_step"
    x_hat = check.finite_array(f, "x_hat", x_hat, (NX_BAR,))
    P = check.psd_matrix(f, "P", P, NX_BAR)
    y = check.finite_array(f, "y", y, (NY,))
    u = check.finite_array(f, "u", u, (4,))
    A = check.finite_array(f, "A", A, (NX_BAR, NX_BAR))
    B = check.finite_array(f, "B", B, (NX_BAR, 4))
    c = check.finite_array(f, "c", c, (NX_BAR,))
    R = check.psd_matrix(f, "R", R, NY, definite=True)
    Q1 = check.psd_matrix(f, "Q1", Q1, NX_BAR)
    Q2 = check.psd_matrix(f, "Q2", Q2, NX_BAR)
    alpha = check.nonnegative(f, "alpha", alpha)
    return _eskf_step(x_hat, P, y, u, A, B, c, R, Q1, Q2, alpha, variant)


def _eskf_step(x_hat, P, y, u, A, B, c, R, Q1, Q2, alpha, variant: str = "paper"):
    """:func:`eskf_step` without the argument checks (the stateful filter's hot path)."""
    C = C_BAR
    PCt = P @ C.T
    S = C @ PCt + R / (1.0 + alpha)
    K = -A @ np.linalg.solve(S.T, PCt.T).T
    x_next = A @ x_hat + B @ u + c - K @ (y - C @ x_hat)
    AKC = A + K @ C
    q1 = _disturbance_term(Q1, alpha, variant)
    P_next = (1.0 + alpha) * AKC @ P @ AKC.T + K @ R @ K.T + q1 + Q2
    P_next = 0.5 * (P_next + P_next.T)
    return x_next, P_next, K


def filtered_estimate(x_hat, P, y, R, alpha):
    """The filtered estimate at step k behind the predictor form of Eq. (15).

    The update of the inflated prior ``P' = (1 + alpha) P`` with ``y``:
    ``G = P' C^T (C P' C^T + R)^-1``, ``x_filt = x_hat + G (y - C x_hat)``,
    ``P_filt = P' - G C P'``, ``C = [I5 0]``. The predictor of
    :func:`eskf_step` is its prediction: ``K = -A G`` and
    ``x_hat+ = A x_filt + B u + c``. :class:`ESKF` keeps it as ``x_filt``,
    ``P_filt``.

    Parameters
    ----------
    x_hat : ndarray (10,)
        Estimate ``[chi; v_W; d_hat]`` at step k (given measurements up to k-1).
    P : ndarray (10, 10)
        Its covariance bound.
    y : ndarray (5,)
        Measurement ``[chi; v_W]`` at step k.
    R : ndarray (5, 5)
        Measurement noise covariance ``R_k``.
    alpha : float
        Inflation ``alpha >= 0``.

    Returns
    -------
    x_filt : ndarray (10,)
    P_filt : ndarray (10, 10)

    Raises
    ------
    ValueError
        As :func:`eskf_step`, naming the argument.
    """
    f = "filtered_estimate"
    x_hat = check.finite_array(f, "x_hat", x_hat, (NX_BAR,))
    P = check.psd_matrix(f, "P", P, NX_BAR)
    y = check.finite_array(f, "y", y, (NY,))
    R = check.psd_matrix(f, "R", R, NY, definite=True)
    alpha = check.nonnegative(f, "alpha", alpha)
    return _filtered_estimate(x_hat, P, y, R, alpha)


def _filtered_estimate(x_hat, P, y, R, alpha):
    """:func:`filtered_estimate` without the argument checks."""
    C = C_BAR
    Pi = (1.0 + alpha) * P
    G = np.linalg.solve(C @ Pi @ C.T + R, C @ Pi).T
    return x_hat + G @ (y - C @ x_hat), Pi - G @ C @ Pi


class FeaturePredictor:
    """Image-feature prediction, Eq. (16).

    ``chi_p <- chi_meas`` on a reliable frame (and ``J_k`` is recomputed there
    from the frame's points and depths); otherwise ``chi_p <- chi_p + T_s J_k nu_k``
    with ``nu_k = [v_W; omega_B]`` from the state measurements.
    """

    def __init__(self, camera):
        self.camera = camera
        self._jacobian = ImageJacobian(camera)
        self.chi_p = None
        self.J = None

    def reset(self) -> None:
        self.chi_p = None
        self.J = None

    def correct(self, chi, eta, z, psi) -> None:
        """A new reliable frame: reset ``chi_p`` (2,), refresh ``J_k`` (2, 6) at ``eta`` (4,), ``z`` (2,) m, ``psi`` (3,) rad."""
        self.chi_p = np.array(chi, dtype=float)
        self.J = self._jacobian(eta, z, psi)

    def predict(self, ts: float, nu) -> np.ndarray:
        """Propagate by ``ts J_k nu`` (open loop) and return ``chi_p`` (2,)."""
        if self.chi_p is None:
            raise RuntimeError("FeaturePredictor.predict before the first reliable frame")
        self.chi_p = self.chi_p + ts * np.dot(self.J, np.asarray(nu, dtype=float))
        return self.chi_p


class ESKF:
    """Stateful ESKF with Eq. (17)'s adaptive ``R_k`` (see the module docstring).

    Parameters
    ----------
    params : ESKFParams
    camera : Camera
    mass : float
        The controller's belief of the mass, kg (> 0).
    rows_y : (float, float)
        Normalized rows of ``eta1``, ``eta2`` (used to write ``J`` through the
        estimated ``chi`` when no fresh frame gives the points).
    compile_step : bool or None
        Compile the step function to C (:func:`vs_lib.estimation.eskf_function.step_function`):
        None (default) when a C compiler is on the PATH, False: CasADi's virtual machine.

    Attributes
    ----------
    x_hat : ndarray (10,) or None
        The predicted estimate ``[chi; v_W; d_hat]`` for the next step (None before :meth:`reset`).
    P : ndarray (10, 10) or None
        Its covariance bound.
    x_filt : ndarray (10,)
        The filtered estimate at the instant of the last step (:attr:`P_filt` its covariance).
    K : ndarray (10, 5)
        The last predictor-form gain of Eq. (15).
    innovation : ndarray (5,)
        The last innovation ``y - C x_hat``.
    backend : str
        How the step function runs: ``"compiled"``, ``"cached"``, ``"casadi-vm"`` or ``"fallback: <why>"``.

    Every step binds these to new arrays: the filter never writes into an
    array it has handed out, only into its own work arrays.
    """

    def __init__(self, params: ESKFParams, camera, mass: float, rows_y, compile_step: bool | None = None):
        self.params = params
        self.compile_step = compile_step
        self.camera = camera
        self.mass = check.positive("ESKF", "mass", mass, unit="kg")
        self.rows_y = tuple(float(y) for y in rows_y)
        self.R0 = np.diag(params.R0)
        self.R1 = np.diag(params.R1)
        self.P0 = np.diag(params.P0)
        self.Q1, self.Q2 = q_matrices(params.q, np.diag(params.S_k))
        self.alpha = alpha_from(self.Q1, self.P0)
        self.x_hat = None
        self.P = None
        self._jacobian = ImageJacobian(camera)
        self._init_step_function()
        self._filt_of = None            # (P, L^T) of the last step, for P_filt
        self._P_filt = None
        self._K = None
        self._nis_of = None             # (P, R_k) of the last step, for nis

    #: Attributes bound to the step function's buffers: not pickled or copied, but bound again.
    _BOUND = ("_step_buffer", "_step_call", "_a_x", "_a_P", "_a_y", "_a_u", "_a_rest")

    def _init_step_function(self) -> None:
        """The step function (:func:`vs_lib.estimation.eskf_function.step_function`) and its arrays.

        The per-step input ``a`` and the output are allocated once per filter;
        the constants ``c`` (mass, gravity, the camera's mounting, ``alpha``,
        ``R0``, ``R1`` and ``q1 + Q2``) are written here, once.
        """
        Q = _disturbance_term(self.Q1, self.alpha, self.params.variant) + self.Q2
        self._c = np.concatenate(([self.mass, GRAVITY], np.ravel(self.camera.R_BC), np.ravel(self.camera.t_BC),
                                  [self.alpha], self.R0.ravel(), self.R1.ravel(), Q.ravel())).astype(float)
        if self._c.shape != (F.N_C,):
            raise ValueError(f"ESKF: the camera's R_BC must be (3, 3) and t_BC (3,), got {self.camera.R_BC!r}, "
                             f"{self.camera.t_BC!r}")
        self._a = np.zeros(F.N_A)
        self._a_out = np.zeros(F.N_OUT)
        self._step_fun, self.backend = F.step_function(self.compile_step)
        self._bind_step_function()

    def _bind_step_function(self) -> None:
        """Bind the arrays of :meth:`_init_step_function` to a buffer of the step function (:data:`_BOUND`)."""
        buf, self._step_call = self._step_fun.buffer()
        buf.set_arg(0, memoryview(self._a))
        buf.set_arg(1, memoryview(self._c))
        buf.set_res(0, memoryview(self._a_out))
        self._step_buffer = buf
        a = self._a
        self._a_x, self._a_y, self._a_u = a[F.A_X:F.A_P], a[F.A_Y:F.A_U], a[F.A_U:F.A_ETA]
        self._a_P = a[F.A_P:F.A_Y].reshape(NX_BAR, NX_BAR)
        self._a_rest = a[F.A_ETA:]

    def __getstate__(self) -> dict:
        # a CasADi buffer is not pickled, and a copied view would no longer write into its array: bind again
        return {k: v for k, v in self.__dict__.items() if k not in self._BOUND and k != "_step_fun"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._step_fun, _ = F.step_function(self.compile_step)
        self._bind_step_function()

    def reset(self, chi0, v0) -> None:
        """Start from a first feature and velocity, ``d_hat = 0``, ``P = P0``."""
        self.x_hat = np.concatenate([np.asarray(chi0, float), np.asarray(v0, float), np.zeros(5)])
        self.P = self.P0.copy()
        self._K = np.zeros((NX_BAR, NY))
        self.innovation = np.zeros(NY)
        self._nis_of = None
        self.rejects = 0
        self.n_rejected = 0
        self.x_filt = self.x_hat.copy()
        self._filt_of = None
        self._P_filt = self.P.copy()

    @property
    def chi(self) -> np.ndarray:
        return self.x_hat[CHI]

    @property
    def v(self) -> np.ndarray:
        return self.x_hat[V]

    @property
    def d_hat(self) -> np.ndarray:
        return self.x_hat[D]

    @property
    def K(self) -> np.ndarray | None:
        """The predictor-form gain (10, 5) of the last step, ``K = -A L`` (zero after :meth:`reset`, None before)."""
        return self._K

    @property
    def P_filt(self) -> np.ndarray | None:
        """Covariance (10, 10) of :attr:`x_filt`: ``(1 + alpha) (P - L C P)`` of the last step (see :meth:`step`).

        Worked out on the first read after a step (the filter itself does not use it); None before :meth:`reset`.
        """
        if self._P_filt is None and self._filt_of is not None:
            P, Lt = self._filt_of
            self._P_filt = (1.0 + self.alpha) * (P - Lt.T @ P[Y, :])
        return self._P_filt

    @property
    def nis(self) -> float:
        """NIS (5 dof) of the last step's innovation, ``e^T (C P C^T + R_k)^-1 e`` (0 before the first step).

        Worked out when read, from that step's prior ``P`` and ``R_k`` (the filter itself does not use it).
        """
        if self._nis_of is None:
            return 0.0
        P, R = self._nis_of
        S_k = C_BAR @ P @ C_BAR.T + R
        return float(self.innovation @ np.linalg.solve(S_k, self.innovation))

    def chi_nis(self, chi_meas) -> float:
        """NIS (2 dof) of a fresh frame's chi (2,) against the prediction, without side effects.

        ``e^T (P_chi + R0_chi)^-1 e`` with ``e = chi_meas - chi_hat`` (:func:`nis_2x2`);
        raises ``numpy.linalg.LinAlgError`` when that 2x2 matrix is singular.
        """
        th_hat, r_hat = self.x_hat[CHI].tolist()
        (p00, p01), (p10, p11) = self.P[CHI, CHI].tolist()
        (r00, r01), (r10, r11) = self.R0[CHI, CHI].tolist()
        th, r = np.asarray(chi_meas, float).tolist()
        return nis_2x2(th - th_hat, r - r_hat, p00 + r00, p01 + r01, p10 + r10, p11 + r11)

    def gate(self, chi_meas) -> bool:
        """True if a fresh frame's chi passes the innovation gate (NIS on chi, 2 dof).

        After ``gate_max_rejects`` rejections in a row the next frame is taken
        whatever its NIS (a re-lock). :class:`vs_lib.estimation.FeatureEstimator`
        does not re-lock this way: it restarts the filter instead, through
        :meth:`chi_nis`.
        """
        p = self.params
        nis = self.chi_nis(chi_meas)
        if nis <= p.gate_chi2 or self.rejects >= p.gate_max_rejects:
            self.rejects = 0
            return True
        self.rejects += 1
        self.n_rejected += 1
        return False

    def step(self, ts: float, y, u, psi, eta=None, z=None, fresh: bool = True) -> np.ndarray:
        """One filter step (Eq. 14-15, with Eq. 17's ``R_k``) with the measurement ``y = [chi; v]`` at this instant.

        Parameters
        ----------
        ts : float
            Step, s (> 0).
        y : array_like (5,)
            ``[chi; v_W]``: the feature (rad, normalized) and the velocity, m/s.
        u : array_like (4,)
            ``[wx, wy, wz, c]``: body rates (rad/s) and collective thrust (N).
        psi : array_like (3,)
            ``(phi, beta, alpha)``, rad.
        eta : array_like (4,), optional
            The frame's points ``(x1, y1, x2, y2)`` (normalized) to write ``J``
            at; without them ``J`` is written at the estimated ``chi`` on the
            feature rows (``theta`` clipped to ``[THETA_MARGIN, pi - THETA_MARGIN]``).
        z : array_like (2,)
            Depths of the two points, m (> 0); needed.
        fresh : bool
            ``R0`` (a detected feature) or ``R1`` (a predicted one), Eq. (17).

        Returns
        -------
        ndarray (10,)
            The predicted estimate for the next step (also :attr:`x_hat`); the
            filtered estimate at this instant is kept in :attr:`x_filt`
            (covariance :attr:`P_filt`).
        """
        if z is None:
            raise ValueError("z (depths of the two feature points, m) is needed to build J")
        if eta is None:
            eta = self._points_of_estimate()
        if not (type(ts) is float and 0.0 < ts < math.inf):
            ts = check.positive("", "ts", ts, unit="s", what="a finite sampling time")
        e, zz, p = self._jacobian.arguments(eta, z, psi)
        P = self.P
        self._a_x[...] = self.x_hat
        self._a_P[...] = P
        self._a_y[...] = y
        self._a_u[...] = u
        self._a_rest[...] = [*e, *zz, *p, ts, 1.0 if fresh else 0.0]
        self._step_call()
        out = self._a_out.copy()              # one new array a step, the attributes views of it
        self.x_hat, self.P = out[F.O_X:F.O_P], out[F.O_P:F.O_XF].reshape(NX_BAR, NX_BAR)
        self.x_filt, self.innovation = out[F.O_XF:F.O_E], out[F.O_E:F.O_LT]
        self._K = out[F.O_K:].reshape(NX_BAR, NY)
        self._filt_of, self._P_filt = (P, out[F.O_LT:F.O_K].reshape(NY, NX_BAR)), None
        self._nis_of = (P, self.R0 if fresh else self.R1)
        return self.x_hat

    def _points_of_estimate(self) -> list:
        """``eta = (x1, y1, x2, y2)`` of the estimated line ``chi`` on the feature rows (``theta`` clipped, :data:`THETA_MARGIN`)."""
        theta, r = self.x_hat[CHI].tolist()
        theta = min(max(theta, THETA_MARGIN), math.pi - THETA_MARGIN)
        if not math.isfinite(theta + r):
            points_from_chi((theta, r), *self.rows_y)     # raises, naming the estimate
        return gen.points_from_chi(theta, r, *self.rows_y, xp=FLOATS)
