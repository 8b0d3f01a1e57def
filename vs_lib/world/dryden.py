"""The Dryden turbulence model (MIL-F-8785C, low altitude), on top of a mean wind."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.world.wind import _Wind

#: One foot, m (the Dryden model is specified in feet).
FT = 0.3048


#: Reference height of the Dryden low-altitude intensities, m (20 ft).
DRYDEN_REF_HEIGHT = 20 * FT


#: Lowest altitude the Dryden low-altitude formulas are used at, m (10 ft, as in
#: MIL-HDBK-1797 implementations; lower altitudes are clamped to it).
DRYDEN_MIN_ALTITUDE = 10 * FT


#: Upper end of the low-altitude Dryden model, m (1000 ft).
DRYDEN_MAX_ALTITUDE = 1000 * FT


#: Smallest airspeed used to turn the Dryden spatial scales into time constants, m/s.
MIN_AIRSPEED = 1.0


#: Below this ``dt / T`` the second-order transition noise uses its Taylor series.
_SERIES_TAU = 1e-3


#: sqrt(3), the zero's weight in the output of the second-order Dryden filter.
_SQRT3 = math.sqrt(3.0)


# ----------------------------------------------------------------- DrydenWind
@dataclasses.dataclass(frozen=True)
class DrydenWindParams:
    """Mean wind plus low-altitude Dryden turbulence (MIL-F-8785C).

    Attributes
    ----------
    mean : tuple of 3 float
        Mean air velocity, m/s in W. Its horizontal direction sets the
        turbulence axes (u along it, v to its left, w up); +x_W if it has no
        horizontal part.
    wind_speed_20ft : float
        Wind speed at 20 ft (6.1 m) that sets the intensities, m/s, >= 0
        (MIL-F-8785C: 15 kt = 7.7 m/s light, 30 kt moderate, 45 kt severe).
    altitude : float
        Flight altitude above the ground, m, in (0, 304.8] (1000 ft); below
        10 ft (3.05 m) the scales and intensities of 10 ft are used.
    airspeed : float or None
        Speed that converts the spatial scales to time constants (Taylor's
        frozen turbulence), m/s, > 0; ``None`` = ``max(|mean|, 1 m/s)``.
    stationary_start : bool
        Draw the first turbulence state from its stationary distribution.
    """

    mean: tuple = (0.0, 0.0, 0.0)
    wind_speed_20ft: float = 3.0
    altitude: float = 3.0
    airspeed: float | None = None
    stationary_start: bool = True

    def __post_init__(self):
        owner = "DrydenWindParams"
        object.__setattr__(self, "mean", check.vector(owner, "mean", self.mean, unit="m/s"))
        object.__setattr__(self, "wind_speed_20ft",
                           check.nonnegative(owner, "wind_speed_20ft", self.wind_speed_20ft, unit="m/s"))
        object.__setattr__(self, "altitude", check.real(owner, "altitude", self.altitude, low=0.0, low_open=True,
                                                        high=DRYDEN_MAX_ALTITUDE, unit="m"))
        if self.airspeed is not None:
            object.__setattr__(self, "airspeed",
                               check.positive(owner, "airspeed", self.airspeed, unit="m/s"))
        object.__setattr__(self, "stationary_start", bool(self.stationary_start))

    # Derived quantities (MIL-F-8785C low altitude, h in ft inside the brackets).
    @property
    def _h_ft(self) -> float:
        return max(self.altitude, DRYDEN_MIN_ALTITUDE) / FT

    @property
    def sigma(self) -> np.ndarray:
        """Turbulence intensities ``(sigma_u, sigma_v, sigma_w)`` (3,), m/s.

        ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``.
        """
        sw = 0.1 * self.wind_speed_20ft
        su = sw / (0.177 + 0.000823 * self._h_ft) ** 0.4
        return np.array([su, su, sw])

    @property
    def scale_lengths(self) -> np.ndarray:
        """Turbulence scale lengths ``(L_u, L_v, L_w)`` (3,), m.

        ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``.
        """
        h = self._h_ft
        lu = h / (0.177 + 0.000823 * h) ** 1.2
        return np.array([lu, lu, h]) * FT

    @property
    def effective_airspeed(self) -> float:
        """Airspeed used for the spatial-to-temporal conversion, m/s."""
        if self.airspeed is not None:
            return self.airspeed
        return max(float(np.linalg.norm(self.mean)), MIN_AIRSPEED)

    @property
    def time_constants(self) -> np.ndarray:
        """``(L_u, L_v, L_w) / V`` (3,), s."""
        return self.scale_lengths / self.effective_airspeed

    @property
    def axes(self) -> np.ndarray:
        """Rows: unit vectors of the turbulence axes u, v, w in W (3, 3)."""
        m = np.array(self.mean)
        hx, hy = m[0], m[1]
        n = math.hypot(hx, hy)
        eu = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else np.array([hx / n, hy / n, 0.0])
        ew = np.array([0.0, 0.0, 1.0])
        return np.stack([eu, np.cross(ew, eu), ew])

    def build(self) -> "DrydenWind":
        return DrydenWind.from_params(self)


def _dryden2_transition(tau: float):
    """Transition matrix and noise factor of the normalized second-order Dryden filter.

    State ``z`` (2,) has identity stationary covariance; ``tau = dt / T``.
    ``z <- F z + G n`` with ``F = exp(-tau) [[1 + tau, tau], [-tau, 1 - tau]]``
    and ``G G^T = I - F F^T`` (exact).
    """
    e1 = math.exp(-tau)
    F = e1 * np.array([[1.0 + tau, tau], [-tau, 1.0 - tau]])
    if tau < _SERIES_TAU:
        t2, t3, t4, t5 = tau**2, tau**3, tau**4, tau**5
        q11 = 4 * t3 / 3 - 2 * t4 + 8 * t5 / 5
        q12 = 2 * t2 - 4 * t3 + 4 * t4 - 8 * t5 / 3
        q22 = 4 * tau - 8 * t2 + 28 * t3 / 3 - 22 * t4 / 3 + 64 * t5 / 15
    else:
        e2 = e1 * e1
        q11 = 1.0 - e2 * (1.0 + 2 * tau + 2 * tau**2)
        q12 = 2.0 * e2 * tau**2
        q22 = 1.0 - e2 * (1.0 - 2 * tau + 2 * tau**2)
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return F, np.array([[l11, 0.0], [l21, l22]])


class DrydenWind(_Wind):
    """Mean wind plus Dryden turbulence, MIL-F-8785C low-altitude form (five filter states, plain floats).

    Spectra (spatial frequency ``Omega``, rad/m), with the intensities and scale
    lengths of :class:`DrydenWindParams` (``sigma``, ``scale_lengths``)::

        Phi_u = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
        Phi_v = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2
        Phi_w = same as Phi_v with L_w, sigma_w

    turned into time with ``omega = V Omega``, i.e. the shaping filters
    ``H_u = sigma_u sqrt(2 T_u / pi) / (1 + T_u s)`` and
    ``H_v = sigma_v sqrt(T_v / pi) (1 + sqrt(3) T_v s) / (1 + T_v s)^2``,
    ``T = L / V``. Realisation: ``u`` is a Gauss-Markov process with time
    constant ``T_u`` and variance ``sigma_u^2``; ``v`` and ``w`` are the output
    ``sigma (z1 + sqrt(3) z2) / 2`` of the critically damped second-order
    filter in coordinates ``z`` whose stationary covariance is the identity.
    Both are discretised exactly (transition ``exp(A dt)``, noise covariance
    ``P - F P F^T``) for whatever interval separates two queries, so the
    variances are exact at any step size. Sample autocorrelations: ``u``
    ``exp(-lag/T_u)``; ``v``, ``w`` ``exp(-lag/T) (1 - lag / (2T))``.

    Simplifications: a point model -- the gust is uniform in space (``p`` is
    ignored), as in the usual flight-path implementations; the altitude,
    airspeed and turbulence axes (aligned with the horizontal mean wind, the
    low-altitude convention) are fixed parameters, not read from the vehicle's
    state, and a slow quadrotor is taken to see the frozen field advected by
    the mean wind (``V = max(|mean|, 1 m/s)``); no angular-rate turbulence
    (``p_g, q_g, r_g``), which matters for wingspans comparable to ``L``, not
    for a 0.5 m quadrotor; altitudes below 10 ft use the 10 ft values.
    """

    Params = DrydenWindParams
    _stochastic = True

    def __init__(self, mean=(0.0, 0.0, 0.0), wind_speed_20ft: float = 3.0, altitude: float = 3.0,
                 airspeed: float | None = None, stationary_start: bool = True):
        self._setup(DrydenWindParams(mean=mean, wind_speed_20ft=wind_speed_20ft, altitude=altitude,
                                     airspeed=airspeed, stationary_start=stationary_start))

    def _setup(self, params):
        super()._setup(params)
        self._mean = tuple(params.mean)                              # 3 floats, m/s in W
        self._sigma = tuple(float(v) for v in params.sigma)          # (sigma_u, sigma_v, sigma_w), m/s
        self._T = params.time_constants
        self._axis_rows = tuple(tuple(row) for row in params.axes.tolist())  # rows u, v, w in W, nested floats
        self._cache_dt = None
        self._cache = None
        self._zu = None           # u's normalized state, float (None before the first query)
        self._zv = None           # v's and w's normalized filter states, 2 floats each
        self._zw = None

    def _reset_state(self):
        self._zu = self._zv = self._zw = None

    @classmethod
    def paper_like(cls) -> "DrydenWind":
        """A Dryden counterpart of the paper's wind case: mean 3 m/s along +y_W.

        ``W20 = 3 m/s`` (the mean wind taken as the 20 ft wind), altitude 3 m
        (the simulated vehicle flies ~2.3 m above a 1.5 m pipe): sigma_w = 0.3,
        sigma_u = sigma_v = 0.59 m/s, L_u = L_v = 23.1 m, L_w = 3.05 m (10 ft clamp),
        time constants 7.7 s and 1.0 s at V = 3 m/s.
        Far gustier than the paper's 0.04 (m/s)^2 -- a stress test.
        """
        return cls(mean=(0.0, 3.0, 0.0), wind_speed_20ft=3.0, altitude=3.0)

    def _transitions(self, dt: float):
        """``(a, b, Fv, Gv, Fw, Gw)`` for a step of ``dt`` s, kept for the last ``dt``.

        ``a``, ``b``: u's decay and noise gain (floats); ``F``, ``G``: the
        second-order filters' transition and noise factor
        (:func:`_dryden2_transition`) as nested tuples of floats, ``G`` lower
        triangular.
        """
        if self._cache_dt != dt:
            Tu, Tv, Tw = self._T
            a = math.exp(-dt / Tu)
            Fv, Gv = _dryden2_transition(dt / Tv)
            Fw, Gw = _dryden2_transition(dt / Tw)
            self._cache = (a, math.sqrt(-math.expm1(-2.0 * dt / Tu)),
                           *(tuple(map(tuple, M.tolist())) for M in (Fv, Gv, Fw, Gw)))
            self._cache_dt = dt
        return self._cache

    def _uvw(self) -> tuple:
        """Current turbulence ``(u, v, w)`` in the turbulence axes, 3 floats, m/s."""
        su, sv, sw = self._sigma
        zv0, zv1 = self._zv
        zw0, zw1 = self._zw
        return su * self._zu, 0.5 * sv * (zv0 + _SQRT3 * zv1), 0.5 * sw * (zw0 + _SQRT3 * zw1)

    def turbulence_uvw(self) -> np.ndarray:
        """Current turbulence ``(u, v, w)`` (3,) in the turbulence axes, m/s (after a query)."""
        if self._zu is None:
            raise RuntimeError("DrydenWind.turbulence_uvw called before velocity()")
        return np.array(self._uvw())

    def velocity(self, t: float, p) -> np.ndarray:
        """Air velocity (3,) m/s in W at time ``t`` (s); ``p`` is ignored (point model).

        Plain float arithmetic on the five filter states (one query per
        physics step); the random draws are the same as ever, five normals
        per step that advances the time (u, v's two, w's two, in that order).
        The small matrix products are written out, so the results agree with
        numpy's BLAS products only to rounding (~1e-16 relative).
        """
        dt = self._advance(t)
        rng = self._rng
        if self._zu is None:
            if self.params.stationary_start:
                n0, n1, n2, n3, n4 = rng.standard_normal(5).tolist()
                self._zu, self._zv, self._zw = n0, (n1, n2), (n3, n4)
            else:
                self._zu, self._zv, self._zw = 0.0, (0.0, 0.0), (0.0, 0.0)
        elif dt > 0:
            a, b, Fv, Gv, Fw, Gw = self._transitions(dt)
            n0, n1, n2, n3, n4 = rng.standard_normal(5).tolist()
            self._zu = a * self._zu + b * n0
            self._zv = _filter_step(Fv, Gv, self._zv, n1, n2)
            self._zw = _filter_step(Fw, Gw, self._zw, n3, n4)
        u, v, w = self._uvw()
        (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = self._axis_rows
        m0, m1, m2 = self._mean
        return np.array((m0 + (u * e00 + v * e10 + w * e20),
                         m1 + (u * e01 + v * e11 + w * e21),
                         m2 + (u * e02 + v * e12 + w * e22)))


def _filter_step(F, G, z, n0: float, n1: float) -> tuple:
    """``F z + G n`` of a second-order filter: ``F`` (2, 2) and lower-triangular ``G`` as nested tuples, 2 floats."""
    (f00, f01), (f10, f11) = F
    (g00, _), (g10, g11) = G
    z0, z1 = z
    return (f00 * z0 + f01 * z1) + g00 * n0, (f10 * z0 + f11 * z1) + (g10 * n0 + g11 * n1)
