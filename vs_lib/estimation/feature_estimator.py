"""Feature and disturbance estimation in the loop: ESKF-PRE, ESKF on frames only, and holding.

:class:`FeatureEstimator` turns the simulator's measurements (state at the
tick rate, image features at the camera rate) into the estimate the VMPC
uses, in one of three modes:

* ``"eskf-pre"`` (the paper's ESKF-PRE, Sec. IV-B): every tick, a fresh
  reliable frame is a measurement with ``R0``; without one, the predictor of
  Eq. (16) supplies a pseudo-measurement with ``R1`` (Eq. 17).
* ``"eskf"`` (the ESKF-VMPC baseline): the filter steps only when a fresh
  reliable frame arrives, over the time since its previous step.
* ``"hold"``: the last reliable frame, held (no filter); the reference that
  prediction has to beat.

Outliers: a fresh frame whose chi fails the ESKF's innovation gate, or whose
widths jump against the last accepted frame's
(:func:`vs_lib.estimation.health.width_consistent`), counts as no frame (in
``"hold"`` mode every reliable frame is taken). More than
``ESKFParams.gate_max_rejects`` rejections in a row mean the filter has lost
its lock (or the camera its senses): the filter is dropped and restarted from
the next reliable frame, rather than re-locked onto whatever comes. A predicted
feature that fails its own gate (:func:`vs_lib.estimation.health.pseudo_measurement_nis`)
is not used either: the filter then steps with zero innovation on chi.

Health: after every step the filter is checked
(:func:`vs_lib.estimation.health.filter_problem`); a failed check, or a step
that raised an arithmetic or linear-algebra error, drops the filter: the
estimator returns None and names the problem in :attr:`FeatureEstimator.problem`
until the next reliable frame restarts it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib.estimation.eskf import CHI, D, ESKF, V, ESKFParams, FeaturePredictor
from vs_lib.estimation.health import HealthParams, filter_problem, pseudo_measurement_nis, width_consistent
from vs_lib.model.unified import GRAVITY

MODES = ("eskf-pre", "eskf", "hold")


@dataclasses.dataclass
class Estimate:
    """The estimator's output at one tick.

    Attributes
    ----------
    chi : ndarray (2,)
        Estimated ``(theta, r)``.
    v : ndarray (3,)
        Estimated velocity in W, m/s.
    d_hat : ndarray (5,)
        Estimated lumped disturbance (zeros in ``"hold"`` mode).
    z : ndarray (2,)
        Depths of the feature points from the last reliable frame, m.
    rho, rho_f : float
        Widths from the last reliable frame, px.
    fresh : bool
        A fresh reliable frame was used at this tick.
    age_s : float
        Time since the last reliable frame was captured, s.
    """

    chi: np.ndarray
    v: np.ndarray
    d_hat: np.ndarray
    z: np.ndarray
    rho: float
    rho_f: float
    fresh: bool
    age_s: float


class FeatureEstimator:
    """See the module docstring.

    Parameters
    ----------
    mode : {"eskf-pre", "eskf", "hold"}
    params : ESKFParams, optional
    health : HealthParams, optional
        Bounds of the health checks (default ``HealthParams()``).
    """

    def __init__(self, mode: str = "eskf-pre", params: ESKFParams | None = None,
                 health: HealthParams | None = None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.params = params or ESKFParams()
        self.health = health or HealthParams()

    def reset(self, scenario) -> None:
        self._camera = scenario.camera
        self._mass = scenario.vehicle.mass
        self._rows = scenario.rows.normalized(scenario.camera)
        self._dt = 1.0 / scenario.state_sensor.rate_hz
        self.eskf = ESKF(self.params, scenario.camera, self._mass, self._rows)
        self.predictor = FeaturePredictor(scenario.camera)
        self._started = False
        self._last = None          # the last accepted ImageMeasurement
        self._t_filter = None      # time of the ESKF's last step ("eskf" mode)
        self.n_fresh = 0
        self.n_rejected = 0
        self.n_pseudo_rejected = 0
        self.n_resets = 0
        self._rejects_in_row = 0
        self.problem: str | None = None   # why the filter was last dropped (None once restarted)

    @property
    def started(self) -> bool:
        """True once a first reliable frame has been seen."""
        return self._started

    def _nominal_thrust(self, psi) -> float:
        # The thrust that holds altitude at this tilt; what is not explained by it is the
        # lumped disturbance's job (used when the controller does not report its thrust).
        return self._mass * GRAVITY / max(0.3, math.cos(psi[0]) * math.cos(psi[1]))

    def update(self, t: float, meas, image, u=None) -> Estimate | None:
        """One tick: the state measurement, a new frame or None, the applied input ``u`` (4,) if known.

        Returns None until the first reliable frame, and after a failed health
        check until the next one (:attr:`problem` says why).
        """
        psi, v_meas, omega = meas.psi, meas.v, meas.omega
        if u is None:
            u = np.array([omega[0], omega[1], omega[2], self._nominal_thrust(psi)])
        img = image if (image is not None and image.reliable) else None
        if not self._started:
            if img is None:
                return None
            self._started = True
            self.problem = None
            self._rejects_in_row = 0
            self._last = img
            self.eskf.reset(img.chi, v_meas)
            self.predictor.correct(img.chi, np.concatenate((img.eta1, img.eta2)), img.z, psi)
            self._t_filter = t
            self.n_fresh += 1
            return self._estimate(t, True)
        fresh = False
        if img is not None:
            if self.mode == "hold" or self._accept(img):
                fresh = True
                self._last = img
                self._rejects_in_row = 0
                self.n_fresh += 1
                self.predictor.correct(img.chi, np.concatenate((img.eta1, img.eta2)), img.z, psi)
            else:
                self.n_rejected += 1
                self._rejects_in_row += 1
                if self._rejects_in_row > self.params.gate_max_rejects:
                    return self._drop(f"lost lock: {self._rejects_in_row} frames in a row failed the gates")
        last = self._last
        if self.mode == "hold":
            return self._estimate(t, fresh, chi=last.chi, v=v_meas)
        try:
            self._step_filter(t, fresh, v_meas, omega, u, psi)
            problem = filter_problem(self.eskf.x_hat, self.eskf.P, self.health)
            if problem is None and not all(map(math.isfinite, self.eskf.x_filt.tolist())):
                problem = "non-finite filtered estimate"
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            problem = f"filter step failed: {type(exc).__name__}: {exc}"
        if problem is not None:
            return self._drop(problem)
        return self._estimate(t, fresh)

    def _accept(self, img) -> bool:
        """A fresh reliable frame passes the chi gate (NIS) and the width gate."""
        last = self._last
        try:
            nis_ok = self.eskf.chi_nis(img.chi) <= self.params.gate_chi2
        except np.linalg.LinAlgError:
            nis_ok = False
        return nis_ok and width_consistent(img.rho, img.rho_f, last.rho, last.rho_f,
                                           img.t_capture - last.t_capture, self.health)

    def _drop(self, problem: str) -> None:
        """Drop the filter for ``problem``; the next reliable frame restarts it."""
        self.problem = problem
        self.n_resets += 1
        self._started = False
        return None

    def _step_filter(self, t, fresh, v_meas, omega, u, psi) -> None:
        """The ESKF's step of this tick (the module docstring gives the modes)."""
        last = self._last
        if self.mode == "eskf-pre":
            if fresh:
                y = np.concatenate((last.chi, v_meas))
                self.eskf.step(self._dt, y, u, psi, eta=np.concatenate((last.eta1, last.eta2)), z=last.z,
                               fresh=True)
            else:
                chi_p = self.predictor.predict(self._dt, np.concatenate((v_meas, omega)))
                ek = self.eskf
                nis = pseudo_measurement_nis(chi_p, ek.x_hat[CHI], ek.P[CHI, CHI], ek.R1[CHI, CHI])
                if not nis <= self.health.pseudo_gate_chi2:   # no information: zero innovation on chi
                    self.n_pseudo_rejected += 1
                    chi_p = ek.x_hat[CHI].copy()
                self.eskf.step(self._dt, np.concatenate((chi_p, v_meas)), u, psi, z=last.z, fresh=False)
        elif fresh:  # "eskf": only on fresh frames, over the time since the previous step
            ts = max(t - self._t_filter, 1e-6)
            self.eskf.step(ts, np.concatenate((last.chi, v_meas)), u, psi,
                           eta=np.concatenate((last.eta1, last.eta2)), z=last.z, fresh=True)
            self._t_filter = t

    def _estimate(self, t, fresh, chi=None, v=None) -> Estimate:
        last = self._last
        if chi is None:   # the filtered estimate at this instant (not the one-step prediction)
            xf = self.eskf.x_filt.copy()      # one copy, three views of it: the filter's array stays its own
            chi, v, d = xf[CHI], xf[V], xf[D]
        else:
            chi, v, d = np.array(chi, float), np.array(v, float), np.zeros(5)
        return Estimate(chi=chi, v=v, d_hat=d, z=np.array(last.z), rho=last.rho, rho_f=last.rho_f, fresh=fresh,
                        age_s=t - last.t_capture)
