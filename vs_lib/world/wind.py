"""Wind models: the air velocity the vehicle flies through, m/s in W.

Every model follows one small protocol (:class:`WindModel`)::

    model.reset(rng)            # start a new realisation; rng: numpy.random.Generator
    model.velocity(t, p)        # -> ndarray (3,), air velocity at time t (s), point p (3,) m in W

and is built from a frozen parameter dataclass with units on every field
(``model.params``; ``Params.build()`` makes a fresh model, ``Model.from_params``
the same). Models keep internal state (the random processes) and are meant to
be queried at non-decreasing times, e.g. once per physics step or at the
stages of an integrator:

- a call at a later time advances the random state exactly over the elapsed
  interval (the processes are linear, Gaussian and time-invariant, so their
  transition over any ``dt`` is known in closed form -- no dependence on the
  step size);
- a call at the same time as the previous one returns the same random part
  (several evaluations within one integrator stage agree);
- a call at an earlier time raises ``ValueError`` (call ``reset`` to restart).

All random draws come from the ``numpy.random.Generator`` handed to
:meth:`reset`; models that draw raise ``RuntimeError`` when queried before it.
The first query after ``reset`` draws the random state from its stationary
distribution (``stationary_start=True``, default) or starts it at zero.

Models: :class:`NoWind`, :class:`ConstantWind`, :class:`GaussianGust` (mean +
Gauss-Markov fluctuation; ``GaussianGust.paper()`` is the paper's wind case),
:class:`DrydenWind` (mean + MIL-F-8785C low-altitude Dryden turbulence) and
:class:`FanJet` (a fan's round jet for the small vehicle's SP-W case).

Conventions: world frame W with z up; velocities are of the air relative to W.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol, runtime_checkable

import numpy as np

from vs_lib import validation as check


# --------------------------------------------------------------------- helpers
def _point(p) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.shape != (3,):
        raise ValueError(f"p must be a point of shape (3,) in m, got shape {p.shape}")
    return p


@runtime_checkable
class WindModel(Protocol):
    """What the simulator needs of a wind model (see the module docstring)."""

    params: object

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new realisation, drawing from ``rng`` from now on."""

    def velocity(self, t: float, p) -> np.ndarray:
        """Air velocity (3,) m/s in W at time ``t`` (s, non-decreasing) and point ``p`` (3,) m in W."""


class _Wind:
    """Shared plumbing: the params, the clock and the generator."""

    Params: type = None
    _stochastic = False

    @classmethod
    def from_params(cls, params):
        """A fresh model with these parameters."""
        if not isinstance(params, cls.Params):
            raise TypeError(f"{cls.__name__}.from_params needs a {cls.Params.__name__}, got {params!r}")
        obj = cls.__new__(cls)
        obj._setup(params)
        return obj

    def _setup(self, params):
        self.params = params
        self._rng = None
        self._t = None

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new realisation; all later random draws come from ``rng``."""
        self._rng = check.generator(f"{type(self).__name__}.reset", "rng", rng)
        self._t = None
        self._reset_state()

    def _reset_state(self):
        pass

    def _advance(self, t) -> float | None:
        """Elapsed time since the previous query (s), ``None`` on the first one."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be a finite time in s, got {t}")
        if self._stochastic and self._rng is None:
            raise RuntimeError(f"{type(self).__name__}.velocity called before reset(rng)")
        last = self._t
        if last is not None and t < last:
            raise ValueError(f"{type(self).__name__}.velocity: t must not decrease "
                             f"(got {t!r} s after {last!r} s); call reset(rng) to restart")
        self._t = t
        return None if last is None else t - last

    def __repr__(self):
        return f"{type(self).__name__}.from_params({self.params!r})"


class _GaussMarkov:
    """Three independent first-order Gauss-Markov (Ornstein-Uhlenbeck) processes, exactly discretised.

    ``x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_k``, ``a = exp(-dt / tau)``, ``n_k ~ N(0, I)``:
    the exact transition of ``dx = -x/tau dt + sigma sqrt(2/tau) dW``, whose stationary
    standard deviation is ``sigma`` and autocorrelation ``exp(-|lag| / tau)``.

    The state is held as three Python floats (one wind vector per physics step,
    where numpy's per-call cost on a 3-vector would dominate); each step draws
    ``rng.standard_normal(3)``, and the arithmetic is numpy's elementwise one
    written out per axis, so the values are the same to the bit. The transition
    ``(a, sigma sqrt(1 - a^2))`` is kept for the last ``dt`` (the physics step,
    in a simulation).

    Parameters
    ----------
    sigma : array_like (3,)
        Stationary standard deviation per axis (units of the process).
    tau : float
        Correlation time, s (> 0).
    stationary_start : bool
        Draw the first state from the stationary distribution (else start at zero).
    """

    def __init__(self, sigma, tau: float, stationary_start: bool):
        self.sigma = tuple(float(v) for v in np.asarray(sigma, dtype=float).reshape(3))
        self.tau = float(tau)
        self.stationary_start = stationary_start
        self.x = None
        self._dt = None           # dt (s) of the kept transition ...
        self._a = 0.0             # ... its decay a = exp(-dt / tau) ...
        self._b_sigma = None      # ... and noise gains sigma sqrt(1 - a^2) per axis

    def reset(self):
        self.x = None

    def step(self, dt, rng) -> tuple:
        """State after ``dt`` s (None or 0: unchanged; the first call draws the start), 3 floats."""
        if self.x is None:
            if self.stationary_start:
                n0, n1, n2 = rng.standard_normal(3).tolist()
                s0, s1, s2 = self.sigma
                self.x = (s0 * n0, s1 * n1, s2 * n2)
            else:
                self.x = (0.0, 0.0, 0.0)
        elif dt is not None and dt > 0:
            if dt != self._dt:
                self._a = math.exp(-dt / self.tau)
                b = math.sqrt(-math.expm1(-2.0 * dt / self.tau))      # sqrt(1 - a^2), accurate for small dt
                s0, s1, s2 = self.sigma
                self._b_sigma = (b * s0, b * s1, b * s2)
                self._dt = dt
            a = self._a
            g0, g1, g2 = self._b_sigma
            n0, n1, n2 = rng.standard_normal(3).tolist()
            x0, x1, x2 = self.x
            self.x = (a * x0 + g0 * n0, a * x1 + g1 * n1, a * x2 + g2 * n2)
        return self.x


# ---------------------------------------------------------------------- NoWind
@dataclasses.dataclass(frozen=True)
class NoWindParams:
    """Still air (no fields)."""

    def build(self) -> "NoWind":
        return NoWind.from_params(self)


class NoWind(_Wind):
    """Still air: ``velocity`` is always zero."""

    Params = NoWindParams

    def __init__(self):
        self._setup(NoWindParams())

    def velocity(self, t: float, p) -> np.ndarray:
        """Zero (3,) m/s."""
        self._advance(t)
        return np.zeros(3)


# ---------------------------------------------------------------- ConstantWind
@dataclasses.dataclass(frozen=True)
class ConstantWindParams:
    """A steady, uniform wind.

    Attributes
    ----------
    velocity : tuple of 3 float
        Air velocity, m/s in W (finite).
    """

    velocity: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "velocity", check.vector("ConstantWindParams", "velocity", self.velocity, unit="m/s"))

    def build(self) -> "ConstantWind":
        return ConstantWind.from_params(self)


class ConstantWind(_Wind):
    """A steady, uniform wind ``velocity`` (3,) m/s in W."""

    Params = ConstantWindParams

    def __init__(self, velocity=(0.0, 0.0, 0.0)):
        self._setup(ConstantWindParams(velocity=velocity))

    def _setup(self, params):
        super()._setup(params)
        self._v = np.array(params.velocity)

    def velocity(self, t: float, p) -> np.ndarray:
        """The constant velocity (3,) m/s in W."""
        self._advance(t)
        return self._v.copy()


# ---------------------------------------------------------------- GaussianGust
@dataclasses.dataclass(frozen=True)
class GaussianGustParams:
    """Mean wind plus a first-order Gauss-Markov fluctuation on each axis of W.

    Attributes
    ----------
    mean : tuple of 3 float
        Mean air velocity, m/s in W.
    variance : float or tuple of 3 float
        Stationary variance of the fluctuation per axis of W, (m/s)^2, >= 0;
        a single number applies to all three axes. Stored as a 3-tuple.
    correlation_time : float
        Correlation time ``tau`` of the fluctuation, s (> 0): the
        autocorrelation at lag ``l`` is ``exp(-|l| / tau)``.
    stationary_start : bool
        Draw the first fluctuation from the stationary distribution (True)
        or start it at zero.
    """

    mean: tuple = (0.0, 0.0, 0.0)
    variance: tuple | float = (0.0, 0.0, 0.0)
    correlation_time: float = 2.0
    stationary_start: bool = True

    def __post_init__(self):
        owner = "GaussianGustParams"
        object.__setattr__(self, "mean", check.vector(owner, "mean", self.mean, unit="m/s"))
        var = np.broadcast_to(np.asarray(self.variance, dtype=float), (3,)) if np.ndim(self.variance) == 0 \
            else np.asarray(self.variance, dtype=float)
        if var.shape != (3,) or not np.all(np.isfinite(var)) or np.any(var < 0):
            raise ValueError(f"{owner}.variance must be >= 0 (m/s)^2, a number or one per axis (3,), "
                             f"got {self.variance!r}")
        object.__setattr__(self, "variance", tuple(float(v) for v in var))
        object.__setattr__(self, "correlation_time",
                           check.positive(owner, "correlation_time", self.correlation_time, unit="s"))
        object.__setattr__(self, "stationary_start", bool(self.stationary_start))

    @property
    def std(self) -> np.ndarray:
        """Stationary standard deviation per axis (3,), m/s."""
        return np.sqrt(self.variance)

    def build(self) -> "GaussianGust":
        return GaussianGust.from_params(self)


class GaussianGust(_Wind):
    """Mean wind plus an exactly discretised Gauss-Markov (Ornstein-Uhlenbeck) fluctuation.

    ``v(t) = mean + x(t)``, each axis of ``x`` an independent stationary Gaussian
    process with variance ``variance`` and autocorrelation
    ``exp(-|lag| / correlation_time)``; between two queries ``dt`` apart,
    ``x <- a x + sqrt(variance (1 - a^2)) n``, ``a = exp(-dt / tau)``,
    ``n ~ N(0, I)``, exact for any ``dt``. Uniform in space (``p`` is ignored).

    Parameters are those of :class:`GaussianGustParams`.
    """

    Params = GaussianGustParams
    _stochastic = True

    def __init__(self, mean=(0.0, 0.0, 0.0), variance=(0.0, 0.0, 0.0), correlation_time: float = 2.0,
                 stationary_start: bool = True):
        self._setup(GaussianGustParams(mean=mean, variance=variance, correlation_time=correlation_time,
                                       stationary_start=stationary_start))

    def _setup(self, params):
        super()._setup(params)
        self._mean = tuple(params.mean)                 # 3 floats, m/s
        self._gm = _GaussMarkov(params.std, params.correlation_time, params.stationary_start)

    def _reset_state(self):
        self._gm.reset()

    @classmethod
    def paper(cls) -> "GaussianGust":
        """The paper's wind case (Sec. V-B): mean 3 m/s along +y_W, variance 0.04 (m/s)^2.

        The fluctuation is on the wind's own direction (y_W) only, as the
        paper states a speed variance along ``y_W``; correlation time 2 s.
        Why not white noise: the authors' Gazebo wind plugin (PX4
        sitl_gazebo ``gazebo_wind_plugin``) draws an independent normal wind
        speed at every plugin update, i.e. white noise at the simulation rate;
        a vehicle of ~1.5 kg low-passes that to almost nothing, and its effect
        would depend on the step size. A Gauss-Markov process with a 2 s
        correlation time keeps the stated mean and variance, is independent of
        the step size, and puts its power (corner frequency 0.08 Hz) in the
        band where the position loop and the ESKF's disturbance estimate
        operate -- a gust lasting a couple of seconds, which is what the
        disturbance estimator is meant to track.
        """
        return cls(mean=(0.0, 3.0, 0.0), variance=(0.0, 0.04, 0.0), correlation_time=2.0)

    def velocity(self, t: float, p) -> np.ndarray:
        """Air velocity (3,) m/s in W at time ``t`` (s); ``p`` is ignored."""
        dt = self._advance(t)
        x0, x1, x2 = self._gm.step(dt, self._rng)
        m0, m1, m2 = self._mean
        return np.array((m0 + x0, m1 + x1, m2 + x2))


# --------------------------------------------------------------------- FanJet
@dataclasses.dataclass(frozen=True)
class FanJetParams:
    """A fan's round jet: localized wind for the small vehicle's SP-W case.

    Attributes
    ----------
    position : tuple of 3 float
        Centre of the fan's exit plane, m in W.
    direction : tuple of 3 float
        Blowing direction (any length > 0; stored normalized).
    exit_speed : float
        Jet speed at the exit, m/s, >= 0.
    exit_radius : float
        Fan (exit) radius ``r0``, m, > 0.
    spread_angle_deg : float
        Growth angle of the jet's Gaussian 1/e radius, deg, in (0, 45)
        (about 6.5 deg for a free round jet; a fan's swirling jet spreads more).
    turbulence_intensity : float
        RMS of the fluctuation per axis as a fraction of the local jet speed,
        - , in [0, 1].
    turbulence_time : float
        Correlation time of the fluctuation (Gauss-Markov), s, > 0.
    background : tuple of 3 float
        Uniform draft added everywhere (e.g. recirculation in a closed room),
        m/s in W.
    """

    position: tuple = (0.0, 0.0, 0.0)
    direction: tuple = (1.0, 0.0, 0.0)
    exit_speed: float = 3.0
    exit_radius: float = 0.2
    spread_angle_deg: float = 12.0
    turbulence_intensity: float = 0.0
    turbulence_time: float = 0.5
    background: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        owner = "FanJetParams"
        object.__setattr__(self, "position", check.vector(owner, "position", self.position, unit="m"))
        d = np.array(check.vector(owner, "direction", self.direction))
        nd = float(np.linalg.norm(d))
        if nd < 1e-12:
            raise ValueError(f"{owner}.direction must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(float(v) for v in d / nd))
        object.__setattr__(self, "exit_speed", check.nonnegative(owner, "exit_speed", self.exit_speed, unit="m/s"))
        object.__setattr__(self, "exit_radius",
                           check.positive(owner, "exit_radius", self.exit_radius, unit="m"))
        object.__setattr__(self, "spread_angle_deg",
                           check.real(owner, "spread_angle_deg", self.spread_angle_deg, low=0.0, low_open=True,
                                      high=45.0, high_open=True, unit="deg"))
        object.__setattr__(self, "turbulence_intensity",
                           check.real(owner, "turbulence_intensity", self.turbulence_intensity, low=0.0, high=1.0))
        object.__setattr__(self, "turbulence_time",
                           check.positive(owner, "turbulence_time", self.turbulence_time, unit="s"))
        object.__setattr__(self, "background", check.vector(owner, "background", self.background, unit="m/s"))

    def build(self) -> "FanJet":
        return FanJet.from_params(self)


class FanJet(_Wind):
    """A fan's round jet: mean velocity field plus optional Gauss-Markov turbulence.

    With ``x = (p - position) . direction`` the distance along the jet axis and
    ``r`` the distance from it, the mean jet is a momentum-conserving Gaussian
    round jet from a virtual origin behind the fan::

        b(x)  = sqrt(2) r0 + x tan(spread)            Gaussian 1/e radius, m
        U_c   = U0 sqrt(2) r0 / b(x)                  centreline speed (~ 1/x far away)
        v     = U_c exp(-(r / b)^2) direction         for x > 0; zero for x <= 0 (behind the fan)

    It carries the exit's momentum flux ``pi r0^2 U0^2`` at every ``x``; with
    the free-jet spread of 6.5 deg the far field is the classical
    ``U_c / U0 = 6.2 (2 r0) / x``. The potential core and the near field (a
    few diameters) are not resolved, the entrainment inflow and the swirl are
    neglected. Optional turbulence: ``intensity |v_jet(p)|`` times a unit
    Gauss-Markov process per axis (time constant ``turbulence_time``), so it
    vanishes where the jet does. Plus a uniform ``background`` draft.
    """

    Params = FanJetParams

    def __init__(self, position=(0.0, 0.0, 0.0), direction=(1.0, 0.0, 0.0), exit_speed: float = 3.0,
                 exit_radius: float = 0.2, spread_angle_deg: float = 12.0, turbulence_intensity: float = 0.0,
                 turbulence_time: float = 0.5, background=(0.0, 0.0, 0.0)):
        self._setup(FanJetParams(position=position, direction=direction, exit_speed=exit_speed,
                                 exit_radius=exit_radius, spread_angle_deg=spread_angle_deg,
                                 turbulence_intensity=turbulence_intensity, turbulence_time=turbulence_time,
                                 background=background))

    def _setup(self, params):
        super()._setup(params)
        self._stochastic = params.turbulence_intensity > 0
        self._p0 = params.position                      # 3 floats, m in W
        self._d = params.direction                      # 3 floats, unit
        self._b0 = math.sqrt(2.0) * params.exit_radius
        self._tan = math.tan(math.radians(params.spread_angle_deg))
        self._bg = params.background                    # 3 floats, m/s in W
        self._gm = _GaussMarkov(np.ones(3), params.turbulence_time, True)

    def _reset_state(self):
        self._gm.reset()

    @classmethod
    def paper_real(cls) -> "FanJet":
        """The fan of the SP-W case (paper Sec. V-C), beside :meth:`Pipeline.cf_straight`.

        The straight 0.2 m pipe runs along +x_W from x = 0 to 3.5 m (inspected
        0.5-3.0 m), axis 0.1 m above the floor; the vehicle flies ~0.39 m above
        the floor. A 0.5 m floor fan (r0 = 0.25 m, 3.5 m/s at the exit) stands
        2 m to the right of the pipe's middle, (1.75, -2.0, 0.4) m, blowing
        across it along +y_W, spread 12 deg, 10 % turbulence with 0.5 s
        correlation. Over the pipe at flight height the jet is 1.6 m/s on its
        axis with a 1/e half-width of 0.78 m: a cross-wind of about 1 m/s or
        more over the middle 1.1 m of the inspected 2.5 m (0.55 m/s or more
        over 1.6 m, 0.12 m/s at its ends), which the vehicle crosses in about
        4 s at 0.3 m/s. The paper gives no fan data ("strong airflow affecting
        the entire experimental area"); these numbers are our choice, made to
        give 1-2 m/s at the pipe. Add a
        ``background`` draft to mimic a closed room.
        """
        return cls(position=(1.75, -2.0, 0.4), direction=(0.0, 1.0, 0.0), exit_speed=3.5, exit_radius=0.25,
                   spread_angle_deg=12.0, turbulence_intensity=0.1, turbulence_time=0.5)

    def mean_velocity(self, p) -> np.ndarray:
        """Mean (turbulence-free) air velocity (3,) m/s at ``p`` (3,) m in W, background included."""
        j0, j1, j2 = self._jet(*_point(p).tolist())
        b0, b1, b2 = self._bg
        return np.array((b0 + j0, b1 + j1, b2 + j2))

    def _jet(self, px: float, py: float, pz: float) -> tuple:
        """The mean jet (background excluded) at the point ``(px, py, pz)`` m in W, 3 floats, m/s.

        Plain float arithmetic (one query per physics step): the dot products
        are summed in axis order, so the result agrees with numpy's (BLAS)
        ``@`` only to rounding (~1e-16 relative).
        """
        (x0, y0, z0), (dx, dy, dz) = self._p0, self._d
        rx, ry, rz = px - x0, py - y0, pz - z0
        x = rx * dx + ry * dy + rz * dz                 # along the axis, m
        if x <= 0.0 or self.params.exit_speed == 0.0:
            return 0.0, 0.0, 0.0
        qx, qy, qz = rx - x * dx, ry - x * dy, rz - x * dz   # from the axis, m
        r2 = qx * qx + qy * qy + qz * qz
        b = self._b0 + x * self._tan
        speed = self.params.exit_speed * self._b0 / b * math.exp(-r2 / (b * b))
        return speed * dx, speed * dy, speed * dz

    def velocity(self, t: float, p) -> np.ndarray:
        """Air velocity (3,) m/s in W at time ``t`` (s) and point ``p`` (3,) m in W."""
        dt = self._advance(t)
        j0, j1, j2 = self._jet(*_point(p).tolist())
        b0, b1, b2 = self._bg
        v0, v1, v2 = b0 + j0, b1 + j1, b2 + j2
        if self._stochastic:
            n0, n1, n2 = self._gm.step(dt, self._rng)
            k = self.params.turbulence_intensity * math.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
            return np.array((v0 + k * n0, v1 + k * n1, v2 + k * n2))
        return np.array((v0, v1, v2))
