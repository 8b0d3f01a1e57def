"""The extended-state Kalman filter (ESKF, Eq. 15) and image-feature prediction (Eq. 16-17).

Extended state ``x_bar = [chi; v_W; d]`` (10,): the line feature (2), the
world-frame velocity (3) and the lumped disturbance on those five channels
(5). Measurement ``y = [chi; v_W]`` (5,), ``C_bar = [I5 0]``.

Layers:

* :func:`eskf_step`: one step of Eq. (15), a pure function in predictor form
  (the estimate at ``k+1`` from the measurement at ``k``).
* :class:`FeaturePredictor`: Eq. (16): between camera frames the feature is
  propagated open loop by ``T_s J_k nu_k`` with ``J_k`` frozen at the last
  reliable frame; a reliable frame resets it.
* :class:`ESKF`: the stateful filter on top. Each step it builds ``A_bar``,
  ``B_bar`` and ``c`` from the generated model (:func:`vs_lib.model.eskf_matrices`:
  ``J`` from the current features and depths, ``R_WB`` from the attitude),
  switches ``R_k`` between ``R0`` and ``R1`` (Eq. 17), gates outliers by their
  innovation, and keeps the gain, the innovation and its NIS.

Gravity: ``c = [ts G g_z; 0]`` with ``g_z = -9.81`` (the paper's ``+G g`` with
``G = e5`` is only right with the signed component, see notebook 02).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import model
from vs_lib import validation as check
from vs_lib.model.features import points_from_chi

NX_BAR = 10      # [chi (2); v (3); d (5)]
NY = 5           # [chi (2); v (3)]
C_BAR = np.hstack([np.eye(NY), np.zeros((NY, NY))])
#: Chi-square quantile (2 dof, 99.9 %) for the innovation gate on chi.
GATE_CHI2_2DOF_999 = 13.815510557964274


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
        parameters once and steps with the unchecked core.)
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
    if variant == "paper":
        q1 = Q1
    elif variant == "bai":
        q1 = (1.0 + 1.0 / alpha) * Q1 if alpha > 0 else Q1
    else:
        raise ValueError(f"variant must be 'paper' or 'bai', got {variant!r}")
    P_next = (1.0 + alpha) * AKC @ P @ AKC.T + K @ R @ K.T + q1 + Q2
    P_next = 0.5 * (P_next + P_next.T)
    return x_next, P_next, K


@dataclasses.dataclass(frozen=True)
class ESKFParams:
    """Tuning of the ESKF (Table II (a); ``q`` is ours).

    Attributes
    ----------
    R0 : tuple (5,)
        Diagonal of ``R_k`` for a fresh image (chi in rad^2 / normalized^2, v in (m/s)^2).
    R1 : tuple (5,)
        Diagonal of ``R_k`` for a predicted feature (Eq. 17), ``R1 >= R0``.
    S_k : tuple (5,)
        Diagonal of the process-noise bound ``S_k``.
    P0 : tuple (10,)
        Diagonal of the initial covariance (> 0).
    q : tuple (5,)
        Bounds on ``E(D_i^2)``, the squared change of each disturbance per
        step. The paper gives none. We take ``(dd/dt)^2 ts^2`` for rates of
        change of the disturbance of about 0.1 (rad/s)/s on the feature
        channels and 1 (m/s^2)/s on the velocity channels, at ts = 0.01 s.
    variant : str
        ``"paper"`` (Eq. 15 as printed) or ``"bai"`` (factor ``1 + 1/alpha``).
    gate_chi2 : float
        Innovation gate on the chi part of a fresh frame (NIS, 2 dof); a frame
        above it is treated as no frame. ``inf`` disables the gate.
    gate_max_rejects : int
        After this many consecutive rejected frames the next one is accepted,
        so that a real jump (or a diverged estimate) cannot lock the filter out.
    """

    R0: tuple = (0.01, 0.01, 0.01, 0.01, 0.01)
    R1: tuple = (0.1, 0.1, 0.01, 0.01, 0.01)
    S_k: tuple = (0.001, 0.001, 0.001, 0.001, 0.001)
    P0: tuple = (0.5,) * 5 + (1.0,) * 5
    q: tuple = (1e-6, 1e-6, 1e-4, 1e-4, 1e-4)
    variant: str = "paper"
    gate_chi2: float = GATE_CHI2_2DOF_999
    gate_max_rejects: int = 5

    @classmethod
    def as_printed(cls) -> "ESKFParams":
        """Eq. (15) exactly as printed, with Table II(a)'s ``R0``, ``R1``, ``S_k``, ``P0`` and *our* ``q``.

        Table II gives ``R0 = 0.01 I``, ``R1 = diag(0.1, 0.1, 0.01, 0.01, 0.01)``,
        ``S_k = 0.001 I`` and ``P0`` (0.5 on the states, 1 on the disturbances)
        but no ``q``: ours is ``(1e-6, 1e-6, 1e-4, 1e-4, 1e-4)`` (see the class
        docstring), which gives ``alpha = sqrt(tr Q1 / tr P0) ~ 0.028``. The
        covariance recursion has no ``(1 + 1/alpha)`` factor on ``Q1``
        (``variant="paper"``). These are the defaults of ``ESKFParams()``.
        """
        return cls()

    @classmethod
    def authors(cls) -> "ESKFParams":
        """The numbers of the authors' public code (their disturbance-observer header).

        ``q = 1e-8`` on every disturbance channel, so ``Q_k = 5 diag(q)``,
        ``Q1 = 4 Q_k`` and ``alpha = sqrt(tr Q1 / tr P0) ~ 3.65e-4``, computed
        once from ``P0`` (0.5 on the states, 1 on the disturbances) as they do;
        the factor ``(1 + 1/alpha)`` on ``Q1`` of Bai's bound (``variant="bai"``);
        ``R0 = 0.01 I``, ``R1 = 0.1 I`` on all five channels (the paper's Table
        II prints 0.01 on the velocity channels of ``R1``), ``S_k = 0.001 I``.
        No noise term is scaled by the step length, as there.
        """
        return cls(R0=(0.01,) * 5, R1=(0.1,) * 5, S_k=(0.001,) * 5, P0=(0.5,) * 5 + (1.0,) * 5,
                   q=(1e-8,) * 5, variant="bai")

    @classmethod
    def step_scaled(cls, step_s: float, frame_period_s: float, base: "ESKFParams | None" = None) -> "ESKFParams":
        """``base`` (default :meth:`as_printed`) with its noise stated per unit time instead of per step (ours).

        Eq. (15) adds ``S_k`` and ``Q1`` (through ``q``) once per filter step, so
        a filter stepping at 100 Hz assumes 1 / (0.01 s x 15 Hz) = 6.7 times
        more process noise per second than one stepping at the 15 Hz frames. Here
        the frame period is the reference: with ``f = step_s / frame_period_s``,
        ``S_k`` and ``q`` are multiplied by ``f`` (a random walk's variance grows
        with time) and ``R1`` on ``chi`` is divided by ``f``: the ``1/f``
        pseudo-measurements of one frame interval all carry that frame's error,
        so together they get the weight of about one measurement. ``alpha`` then
        follows from the scaled ``Q1`` by its formula. For a filter that steps
        once per frame (``f = 1``) this is ``base`` itself.

        Parameters
        ----------
        step_s : float
            The filter's step, s (> 0, at most ``frame_period_s``).
        frame_period_s : float
            The camera's frame period, s (> 0).
        base : ESKFParams, optional
        """
        for name, v in (("step_s", step_s), ("frame_period_s", frame_period_s)):
            check.positive("ESKFParams.step_scaled", name, v, unit="s", types=(int, float))
        if step_s > frame_period_s * (1 + 1e-9):
            raise ValueError(f"ESKFParams.step_scaled: step_s must be <= frame_period_s "
                             f"({frame_period_s:g} s), got {step_s:g} s")
        base = base if base is not None else cls.as_printed()
        f = min(1.0, step_s / frame_period_s)
        R1 = (base.R1[0] / f, base.R1[1] / f) + tuple(base.R1[2:])
        return dataclasses.replace(base, S_k=tuple(f * x for x in base.S_k), q=tuple(f * x for x in base.q),
                                   R1=R1)

    def __post_init__(self):
        for name, n in (("R0", 5), ("R1", 5), ("S_k", 5), ("P0", 10), ("q", 5)):
            check.diagonal("ESKFParams", name, getattr(self, name), n)
        if np.any(np.asarray(self.P0) <= 0):
            raise ValueError(f"ESKFParams.P0 must be positive definite (all diagonal entries > 0), got {self.P0}")
        if np.any(np.asarray(self.R0) <= 0):
            raise ValueError(f"ESKFParams.R0 must be positive definite (entries > 0), got {self.R0}")
        if np.any(np.asarray(self.R1) < np.asarray(self.R0)):
            raise ValueError(f"ESKFParams.R1 must be >= R0 entry by entry (Eq. 17), got R1={self.R1}, R0={self.R0}")
        if self.variant not in ("paper", "bai"):
            raise ValueError(f"ESKFParams.variant must be 'paper' or 'bai', got {self.variant!r}")
        if not self.gate_chi2 > 0:
            raise ValueError(f"ESKFParams.gate_chi2 must be > 0, got {self.gate_chi2}")
        if int(self.gate_max_rejects) != self.gate_max_rejects or self.gate_max_rejects < 0:
            raise ValueError(f"ESKFParams.gate_max_rejects must be a whole number >= 0, got {self.gate_max_rejects}")


#: Named filter tunings (:func:`tuning`): Eq. (15) as printed with our q, the authors' code, per unit time.
TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED = "as-printed", "authors", "step-scaled"
TUNINGS = (TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED)


def tuning(name: str, step_s: float, frame_period_s: float) -> ESKFParams:
    """The :class:`ESKFParams` preset called ``name`` for a filter stepping every ``step_s`` s.

    Parameters
    ----------
    name : str
        One of :data:`TUNINGS`: ``"as-printed"`` (:meth:`ESKFParams.as_printed`),
        ``"authors"`` (:meth:`ESKFParams.authors`) or ``"step-scaled"``
        (:meth:`ESKFParams.step_scaled` of the as-printed numbers).
    step_s : float
        The filter's nominal step, s: the state period for ESKF-PRE, the frame
        period for the frames-only ESKF (only ``"step-scaled"`` uses it).
    frame_period_s : float
        The camera's frame period, s.
    """
    if name == TUNING_AS_PRINTED:
        return ESKFParams.as_printed()
    if name == TUNING_AUTHORS:
        return ESKFParams.authors()
    if name == TUNING_STEP_SCALED:
        return ESKFParams.step_scaled(step_s, frame_period_s)
    raise ValueError(f"ESKF tuning must be one of {TUNINGS}, got {name!r}")


class FeaturePredictor:
    """Image-feature prediction, Eq. (16).

    ``chi_p <- chi_meas`` on a reliable frame (and ``J_k`` is recomputed there
    from the frame's points and depths); otherwise ``chi_p <- chi_p + T_s J_k nu_k``
    with ``nu_k = [v_W; omega_B]`` from the state measurements.
    """

    def __init__(self, camera):
        self.camera = camera
        self.chi_p = None
        self.J = None

    def reset(self) -> None:
        self.chi_p = None
        self.J = None

    def correct(self, chi, eta, z, psi) -> None:
        """A new reliable frame: reset ``chi_p`` and refresh ``J_k``."""
        self.chi_p = np.array(chi, dtype=float)
        self.J = model.image_jacobian(eta, z, psi, self.camera)

    def predict(self, ts: float, nu) -> np.ndarray:
        """Propagate by ``ts J_k nu`` (open loop) and return ``chi_p`` (2,)."""
        if self.chi_p is None:
            raise RuntimeError("FeaturePredictor.predict before the first reliable frame")
        self.chi_p = self.chi_p + ts * (self.J @ np.asarray(nu, dtype=float))
        return self.chi_p


class ESKF:
    """Stateful ESKF with Eq. (17)'s adaptive ``R_k`` (see the module docstring).

    Parameters
    ----------
    params : ESKFParams
    camera : Camera
    mass : float
        The controller's belief of the mass, kg.
    rows_y : (float, float)
        Normalized rows of ``eta1``, ``eta2`` (used to write ``J`` through the
        estimated ``chi`` when no fresh frame gives the points).
    """

    def __init__(self, params: ESKFParams, camera, mass: float, rows_y):
        self.params = params
        self.camera = camera
        self.mass = float(mass)
        self.rows_y = tuple(rows_y)
        self.R0 = np.diag(params.R0)
        self.R1 = np.diag(params.R1)
        self.P0 = np.diag(params.P0)
        self.Q1, self.Q2 = q_matrices(params.q, np.diag(params.S_k))
        self.alpha = alpha_from(self.Q1, self.P0)
        self.x_hat = None
        self.P = None

    def reset(self, chi0, v0) -> None:
        """Start from a first feature and velocity, ``d_hat = 0``, ``P = P0``."""
        self.x_hat = np.concatenate([np.asarray(chi0, float), np.asarray(v0, float), np.zeros(5)])
        self.P = self.P0.copy()
        self.K = np.zeros((NX_BAR, NY))
        self.innovation = np.zeros(NY)
        self.nis = 0.0
        self.rejects = 0
        self.n_rejected = 0
        self.x_filt = self.x_hat.copy()
        self.P_filt = self.P.copy()

    @property
    def chi(self) -> np.ndarray:
        return self.x_hat[0:2]

    @property
    def v(self) -> np.ndarray:
        return self.x_hat[2:5]

    @property
    def d_hat(self) -> np.ndarray:
        return self.x_hat[5:10]

    def chi_nis(self, chi_meas) -> float:
        """NIS (2 dof) of a fresh frame's chi against the prediction, without side effects."""
        innov = np.asarray(chi_meas, float) - self.x_hat[0:2]
        S = self.P[0:2, 0:2] + self.R0[0:2, 0:2]
        return float(innov @ np.linalg.solve(S, innov))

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
        """One filter step with the measurement ``y = [chi; v]`` (5,) at this instant.

        ``J`` comes from the frame's points ``eta`` (4,) and depths ``z`` (2,)
        when given, else from the estimated ``chi`` on the feature rows at
        depths ``z``. ``fresh`` selects ``R0`` (a detected feature) or ``R1``
        (a predicted one), Eq. (17). Returns the predicted estimate for the next
        step (10,); the filtered estimate at this instant is kept in ``x_filt``
        (covariance ``P_filt``).
        """
        if z is None:
            raise ValueError("z (depths of the two feature points, m) is needed to build J")
        if eta is None:
            chi_for_J = self.x_hat[0:2].copy()
            chi_for_J[0] = min(max(chi_for_J[0], 1e-3), math.pi - 1e-3)
            e1, e2 = points_from_chi(chi_for_J, *self.rows_y)
            eta = np.concatenate([e1, e2])
        J = model.image_jacobian(eta, z, psi, self.camera)
        A, B, c = model.eskf_matrices(J, psi, self.mass, ts)
        R = self.R0 if fresh else self.R1
        y = np.asarray(y, float)
        self.innovation = y - C_BAR @ self.x_hat
        S = C_BAR @ self.P @ C_BAR.T + R
        self.nis = float(self.innovation @ np.linalg.solve(S, self.innovation))
        # The filtered estimate at this instant (the predictor form below returns the
        # estimate one step ahead): x + P' C^T (C P' C^T + R)^-1 (y - C x), P' = (1 + alpha) P.
        Pi = (1.0 + self.alpha) * self.P
        G = np.linalg.solve(C_BAR @ Pi @ C_BAR.T + R, C_BAR @ Pi).T
        self.x_filt = self.x_hat + G @ self.innovation
        self.P_filt = Pi - G @ C_BAR @ Pi
        self.x_hat, self.P, self.K = _eskf_step(self.x_hat, self.P, y, np.asarray(u, float), A, B, c, R,
                                               self.Q1, self.Q2, self.alpha, self.params.variant)
        return self.x_hat
