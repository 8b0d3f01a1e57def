"""The multi-rate measurement model of Eq. (2): fast state measurements, slow image features.

* :class:`StateSensor`: ``y_s = x_s + n_s`` at a high rate (default 100 Hz):
  position, world-frame velocity, Euler angles and body rates with optional
  Gaussian noise.
* :class:`CameraSensor`: image features at a low rate (default 15 Hz), with a
  latency, additive Gaussian noise ``N(0, sigma^2 I)`` on ``chi``, lost frames
  (independent dropouts and bursts, a two-state Gilbert-Elliott chain) and
  outliers (a false edge on a row, as in the paper's Fig. 10, which the
  detector does *not* flag: an estimator has to reject it).

* :class:`MeasurementNoise`: the comparative study's *added* noise
  ``N(0, sigma^2 I)`` and where it goes. The paper (Sec. V-A) adds it to the
  simulator's ground-truth state measurement; the authors' simulation code
  adds it to the three velocities and the three Euler angles of the state
  message and nothing to the features, which come from the camera's own
  detection (placement ``"state"``, the default). ``"state+chi"`` also adds it
  to ``chi``: a robustness case of ours, never the paper's experiment.

All randomness comes from the ``numpy.random.Generator`` given to ``reset``.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model.camera import Camera
from vs_lib.model.features import line_feature
from vs_lib.sensing.silhouette import FULL, PARTIAL, PipelineView


@dataclasses.dataclass(frozen=True)
class StateSensorParams:
    """High-rate state measurement (Eq. 2, ``y_s``).

    Attributes
    ----------
    rate_hz : float
        Measurement rate, Hz (> 0).
    sigma_p : float
        Position noise standard deviation, m.
    sigma_v : float
        Velocity noise standard deviation, m/s.
    sigma_psi : float
        Euler-angle noise standard deviation, rad.
    sigma_omega : float
        Body-rate noise standard deviation, rad/s.
    """

    rate_hz: float = 100.0
    sigma_p: float = 0.0
    sigma_v: float = 0.0
    sigma_psi: float = 0.0
    sigma_omega: float = 0.0

    def __post_init__(self):
        C = type(self).__name__
        check.positive(C, "rate_hz", self.rate_hz, unit="Hz")
        for n, unit in (("sigma_p", "m"), ("sigma_v", "m/s"), ("sigma_psi", "rad"), ("sigma_omega", "rad/s")):
            check.nonnegative(C, n, getattr(self, n), unit=unit)


@dataclasses.dataclass(frozen=True)
class StateMeasurement:
    """One state measurement.

    Attributes
    ----------
    t : float
        Time, s.
    p : ndarray (3,)
        Position in W, m.
    v : ndarray (3,)
        Velocity in W, m/s.
    psi : ndarray (3,)
        ``(phi, beta, alpha)``, rad.
    omega : ndarray (3,)
        Body rates, rad/s.
    """

    t: float
    p: np.ndarray
    v: np.ndarray
    psi: np.ndarray
    omega: np.ndarray


#: The paper's placement of the added noise: the state sensor's velocity and Euler angles only.
NOISE_ON_STATE = "state"
#: Robustness case (ours): the same noise on the state sensor *and* on every delivered ``chi``.
NOISE_ON_STATE_AND_CHI = "state+chi"
NOISE_PLACEMENTS = (NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI)


@dataclasses.dataclass(frozen=True)
class MeasurementNoise:
    """The study's added measurement noise ``N(0, sigma^2 I)`` and where it is added.

    The noise is added on top of the sensors' own settings (a camera model's
    detection noise stays as it is). Everything downstream sees the noisy
    values: the ESKF's velocity measurement, the attitude that builds the
    image Jacobian of the feature predictor (Eq. 16) and of the filter, and the
    MPC's initial state. Body rates get no added noise (neither in the
    authors' code).

    Attributes
    ----------
    sigma2 : float
        Variance ``sigma^2`` (>= 0): (m/s)^2 on each velocity component, rad^2
        on each Euler angle and, with ``"state+chi"``, rad^2 on ``theta`` and
        normalized^2 on ``r``. The paper's values are 0.001 and 0.01.
    placement : str
        :data:`NOISE_ON_STATE` (the paper's: velocity and Euler angles of the
        state measurement) or :data:`NOISE_ON_STATE_AND_CHI` (also on ``chi``).
    """

    sigma2: float = 0.0
    placement: str = NOISE_ON_STATE

    def __post_init__(self):
        check.nonnegative("MeasurementNoise", "sigma2", self.sigma2, types=(int, float), what="a finite variance")
        if self.placement not in NOISE_PLACEMENTS:
            raise ValueError(f"MeasurementNoise.placement must be one of {NOISE_PLACEMENTS}, "
                             f"got {self.placement!r}")

    @property
    def on_chi(self) -> bool:
        """True when ``chi`` gets the noise too (the robustness case)."""
        return self.placement == NOISE_ON_STATE_AND_CHI and self.sigma2 > 0

    def apply(self, state: "StateSensorParams", camera: "CameraSensorParams"):
        """The sensor parameters with this noise added: ``(StateSensorParams, CameraSensorParams)``.

        Variances add: a sensor's own ``sigma_v``, ``sigma_psi`` and ``sigma2_chi``
        are kept and this noise comes on top.
        """
        if self.sigma2 == 0:
            return state, camera
        s2 = float(self.sigma2)
        state = dataclasses.replace(state, sigma_v=math.sqrt(state.sigma_v ** 2 + s2),
                                    sigma_psi=math.sqrt(state.sigma_psi ** 2 + s2))
        if self.on_chi:
            camera = dataclasses.replace(camera, sigma2_chi=camera.sigma2_chi + s2)
        return state, camera

    def describe(self) -> str:
        """A short text, e.g. ``"sigma^2 = 0.001 on v, psi"``."""
        if self.sigma2 == 0:
            return "no added noise"
        return f"sigma^2 = {self.sigma2:g} on v, psi" + (", chi" if self.on_chi else "")


class StateSensor:
    """Adds Gaussian noise to the true state at the state rate."""

    def __init__(self, params: StateSensorParams):
        self.params = params
        self._rng = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def measure(self, t: float, p, v, psi, omega) -> StateMeasurement:
        pr, rng = self.params, self._rng

        def noisy(x, s):
            return np.array(x, dtype=float) + (rng.normal(0.0, s, 3) if s > 0 else 0.0)

        return StateMeasurement(t=t, p=noisy(p, pr.sigma_p), v=noisy(v, pr.sigma_v),
                                psi=noisy(psi, pr.sigma_psi), omega=noisy(omega, pr.sigma_omega))


@dataclasses.dataclass(frozen=True)
class CameraSensorParams:
    """Low-rate, noisy, sometimes wrong image features (Eq. 2, ``y_chi``).

    Attributes
    ----------
    rate_hz : float
        Frame rate, Hz (> 0).
    latency_s : float
        Delay from capture to delivery, s (>= 0).
    sigma2_chi : float
        Variance of the additive Gaussian noise on ``theta`` (rad^2) and ``r``
        (normalized^2), the paper's ``sigma^2`` (0.001 and 0.01).
    sigma_rho_px : float
        Standard deviation of the noise on the widths ``rho``, ``rho_f``, px.
    p_dropout : float
        Probability that a frame is lost, independently, in [0, 1].
    p_burst : float
        Per-frame probability of entering a burst of lost frames, in [0, 1].
    burst_mean_frames : float
        Mean length of a burst, frames (>= 1; geometric lengths).
    p_outlier : float
        Probability that a delivered frame carries a false edge, in [0, 1].
    outlier_shift_px : float
        Scale of a false edge's displacement, px (uniform in 0.5 to 1.5 times this).
    dead_windows : tuple of (float, float)
        Intervals ``(t_start, t_end)`` of capture time, s, in which the camera
        delivers nothing (a dead camera or link; ``0 <= t_start < t_end``,
        ``t_end`` may be ``inf``). Frames captured there are lost; the random
        draws of every frame are made as without the window, so the rest of
        the run sees the same noise.
    """

    rate_hz: float = 15.0
    latency_s: float = 0.0
    sigma2_chi: float = 0.0
    sigma_rho_px: float = 0.0
    p_dropout: float = 0.0
    p_burst: float = 0.0
    burst_mean_frames: float = 5.0
    p_outlier: float = 0.0
    outlier_shift_px: float = 120.0
    dead_windows: tuple = ()

    def __post_init__(self):
        C = type(self).__name__
        if not isinstance(self.dead_windows, (tuple, list)):
            raise TypeError(f"{C}.dead_windows must be a tuple of (t_start, t_end) pairs, s, "
                            f"got {type(self.dead_windows).__name__}")
        for i, w in enumerate(self.dead_windows):
            ok = isinstance(w, (tuple, list)) and len(w) == 2
            if ok:
                try:
                    a, b = float(w[0]), float(w[1])
                except (TypeError, ValueError):
                    ok = False
                else:
                    ok = math.isfinite(a) and 0.0 <= a < b and not math.isnan(b)
            if not ok:
                raise ValueError(f"{C}.dead_windows[{i}] must be a pair (t_start, t_end) of times in s with "
                                 f"0 <= t_start < t_end (t_end may be inf), got {w!r}")
        check.positive(C, "rate_hz", self.rate_hz, unit="Hz")
        for n, unit in (("latency_s", "s"), ("sigma2_chi", "(variance)"), ("sigma_rho_px", "px"),
                        ("outlier_shift_px", "px")):
            check.nonnegative(C, n, getattr(self, n), unit=unit)
        for n in ("p_dropout", "p_burst", "p_outlier"):
            check.probability(C, n, getattr(self, n))
        if not self.burst_mean_frames >= 1:
            raise ValueError(f"CameraSensorParams.burst_mean_frames must be >= 1 frame, got {self.burst_mean_frames}")


#: Ground-truth labels of what happened to a frame (for logs and metrics only).
EVENT_OK, EVENT_OUTLIER, EVENT_PARTIAL, EVENT_LOST, EVENT_NOT_VISIBLE = range(5)
EVENT_NAMES = ("ok", "outlier", "partial", "lost", "not visible")


@dataclasses.dataclass(frozen=True, eq=False)
class ImageMeasurement:
    """One delivered detection of the pipe.

    Attributes
    ----------
    t_capture : float
        Capture time, s (the features describe this instant).
    t_arrival : float
        Delivery time, s (``t_capture + latency``).
    chi : ndarray (2,)
        Measured ``(theta, r)`` (rad, normalized), noise included.
    eta1, eta2 : ndarray (2,)
        Measured midline points (normalized).
    rho, rho_f : float
        Measured widths on the centre and front rows, px.
    z : ndarray (2,)
        Depths from the widths (Eq. 6), m.
    reliable : bool
        The detector's own flag: both edges found inside the image on both rows.
    event : int
        What really happened (``EVENT_*``), for logging; controllers must not use it.
    """

    t_capture: float
    t_arrival: float
    chi: np.ndarray
    eta1: np.ndarray
    eta2: np.ndarray
    rho: float
    rho_f: float
    z: np.ndarray
    reliable: bool
    event: int


class CameraSensor:
    """Turns exact views into delayed, noisy, intermittent detections."""

    def __init__(self, params: CameraSensorParams, camera: Camera, D: float):
        self.params = params
        self.camera = camera
        self.D = float(D)
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._in_burst = False
        self._queue: collections.deque[ImageMeasurement] = collections.deque()
        self.last_event = EVENT_NOT_VISIBLE

    def capture(self, t: float, view: PipelineView) -> int:
        """Capture a frame at time ``t`` from the exact ``view``; returns its ``EVENT_*``.

        A detection (reliable or not) is queued for delivery after the latency.
        """
        pr, rng = self.params, self._rng
        # Burst chain: enter with p_burst, leave with 1 / mean length (geometric).
        if self._in_burst:
            self._in_burst = rng.random() >= 1.0 / pr.burst_mean_frames
        elif pr.p_burst > 0 and rng.random() < pr.p_burst:
            self._in_burst = True
        dropped = rng.random() < pr.p_dropout if pr.p_dropout > 0 else False
        outlier = rng.random() < pr.p_outlier if pr.p_outlier > 0 else False
        noise_chi = rng.normal(0.0, math.sqrt(pr.sigma2_chi), 2) if pr.sigma2_chi > 0 else np.zeros(2)
        noise_rho = rng.normal(0.0, pr.sigma_rho_px, 2) if pr.sigma_rho_px > 0 else np.zeros(2)
        # (-1, 1)[integers(2)]: the draw and the value of rng.choice((-1.0, 1.0)), at a seventh of its cost
        side, row_sel, sign, mag = rng.integers(2), rng.integers(3), (-1.0, 1.0)[rng.integers(2)], rng.uniform(0.5, 1.5)
        dead = any(a <= t < b for a, b in pr.dead_windows)
        if self._in_burst or dropped or dead:
            self.last_event = EVENT_LOST
            return EVENT_LOST
        if view.status != FULL:
            event = EVENT_PARTIAL if view.status == PARTIAL else EVENT_NOT_VISIBLE
            self.last_event = event
            if event == EVENT_PARTIAL:
                nan2 = np.full(2, np.nan)
                self._queue.append(ImageMeasurement(t, t + pr.latency_s, nan2, nan2, nan2, math.nan, math.nan,
                                                    nan2, False, event))
            return event
        cam = self.camera
        edge_x = np.array(view.edge_x, dtype=float)          # [row, side]
        event = EVENT_OK
        if outlier:
            # A false edge: one edge on one row (or on both rows) jumps by a few tens of px.
            shift = sign * mag * pr.outlier_shift_px / cam.fu
            rows_hit = (0, 1) if row_sel == 2 else (int(row_sel),)
            for row in rows_hit:
                edge_x[row, side] += shift
            event = EVENT_OUTLIER
        (x00, x01), (x10, x11) = edge_x.tolist()
        eta1 = np.array([(x00 + x01) / 2, view.eta1[1]])          # the rows' means, as ndarray.mean forms them
        eta2 = np.array([(x10 + x11) / 2, view.eta2[1]])
        n_rho, n_rho_f = noise_rho.tolist()
        rho = cam.fu * (x01 - x00) + n_rho
        rho_f = cam.fu * (x11 - x10) + n_rho_f
        if rho <= 1.0 or rho_f <= 1.0:       # the false edge crossed the true one: nothing sensible detected
            self.last_event = EVENT_LOST
            return EVENT_LOST
        chi = line_feature(eta1, eta2) + noise_chi
        z = np.array([cam.fu * self.D / rho, cam.fu * self.D / rho_f])
        self._queue.append(ImageMeasurement(t, t + pr.latency_s, chi, eta1, eta2, float(rho), float(rho_f), z,
                                            True, event))
        self.last_event = event
        return event

    def deliver(self, t: float) -> ImageMeasurement | None:
        """The newest detection that has arrived by time ``t`` (older undelivered ones are dropped)."""
        out = None
        while self._queue and self._queue[0].t_arrival <= t + 1e-12:
            out = self._queue.popleft()
        return out
