"""Classical IBVS for the line feature with a null-space cruise (the paper's first baseline).

The feature error ``e = chi - chi_d`` with ``chi_d = (pi/2, 0)`` is driven to
zero exponentially, ``e_dot = -lambda e``, by the 6-DOF twist

    nu = -J_W^+ Lambda e + (I - J_W^+ J) nu_cruise

(Chaumette & Hutchinson 2006; Velasco-Sanchez et al. 2024 for the line and
the cruise), where ``J`` (2x6) is the image Jacobian of Eq. (8),
``J_W^+ = W^-1 J^T (J W^-1 J^T)^-1`` is the ``W``-weighted pseudo-inverse and
``nu_cruise`` carries the inspection speed along the heading and the
terrain-adaptive vertical velocity of Eq. (24). Since ``J J_W^+ = I``, the
projected cruise does not disturb the feature error: ``J (I - J_W^+ J) = 0``.

A quadrotor cannot follow the roll and pitch rates of a 6-DOF twist: it
tilts to accelerate. The heavy weights ``W = diag(1, 1, 1, 50, 50, 1)`` make
the pseudo-inverse use translation instead of roll/pitch; what remains of
``omega_x``, ``omega_y`` is dropped, the world velocity goes to the velocity
autopilot and ``omega_z`` becomes the yaw rate (through ``M``).

Failsafe (:mod:`vs_lib.controllers.failsafe`, ours: the paper's IBVS has
none): a command is held at most ``max_blind_s`` without a reliable frame;
then the failsafe's velocity hold takes over until a run of reliable frames.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import model
from vs_lib import validation as check
from vs_lib.controllers.failsafe import TRACK, Failsafe, FailsafeParams, hold_command
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.model.geometry import euler_rate_matrix
from vs_lib.vehicle.commands import VelocityCommand

CHI_D = np.array([math.pi / 2, 0.0])


def weighted_pseudo_inverse(J, W) -> np.ndarray:
    """``W^-1 J^T (J W^-1 J^T)^-1`` (6, 2) for a full-row-rank ``J`` (2, 6) and ``W`` > 0."""
    Wi = np.linalg.inv(W)
    return Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)


def ibvs_twist(J, e, gain, W, nu_cruise) -> np.ndarray:
    """The IBVS twist (6,) of the module docstring: ``-J_W^+ Lambda e + (I - J_W^+ J) nu_cruise``."""
    Jp = weighted_pseudo_inverse(J, W)
    return -Jp @ (gain @ e) + (np.eye(6) - Jp @ J) @ nu_cruise


@dataclasses.dataclass(frozen=True)
class IBVSParams:
    """Gains of the IBVS baseline.

    Attributes
    ----------
    gain : tuple (2,)
        Exponential rates ``(lambda_theta, lambda_r)``, 1/s (> 0).
    W : tuple (6,)
        Diagonal weights of the pseudo-inverse on ``[v_W; omega_B]`` (> 0);
        the authors' ``(1, 1, 1, 50, 50, 1)``.
    terrain : TerrainLawParams or None
        Eq. (24); None: ``c_v`` from the camera, the authors' gains.
    max_speed : float
        Bound on the commanded speed, m/s (> 0).
    max_yaw_rate : float
        Bound on the commanded yaw rate, rad/s (> 0).
    max_blind_s : float
        Blind-flight limit: longest hold of a command without a reliable frame, s
        (> 0; ours: 0.5 s, as ESKF-VMPC's ``max_hold_s``).
    failsafe : FailsafeParams
        The failsafe's resume, wait and give-up limits.
    """

    gain: tuple = (0.6, 0.6)
    W: tuple = (1.0, 1.0, 1.0, 50.0, 50.0, 1.0)
    terrain: TerrainLawParams | None = None
    max_speed: float = 2.0
    max_yaw_rate: float = 1.0
    max_blind_s: float = 0.5
    failsafe: FailsafeParams = FailsafeParams()

    def __post_init__(self):
        g = np.asarray(self.gain, dtype=float)
        if g.shape != (2,) or not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ValueError(f"IBVSParams.gain must be two rates > 0 1/s, got {self.gain}")
        w = np.asarray(self.W, dtype=float)
        if w.shape != (6,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"IBVSParams.W must be six diagonal weights > 0, got {self.W}")
        for name, unit in (("max_speed", "m/s"), ("max_yaw_rate", "rad/s"), ("max_blind_s", "s")):
            check.positive("IBVSParams", name, getattr(self, name), unit=unit)
        if not isinstance(self.failsafe, FailsafeParams):
            raise TypeError(f"IBVSParams.failsafe must be a FailsafeParams, got {type(self.failsafe).__name__}")


class IBVSController:
    """The IBVS baseline on the velocity interface; a new command on every reliable frame, held in between."""

    name = "ibvs"

    def __init__(self, params: IBVSParams | None = None):
        self.params = params or IBVSParams()

    def reset(self, scenario) -> None:
        p = self.params
        self._camera = scenario.camera
        self._v_hd = scenario.v_hd
        self._rho_d = scenario.rho_d
        self._terrain = p.terrain or TerrainLawParams.for_camera(scenario.camera)
        self._gain = np.diag(p.gain)
        self._W = np.diag(p.W)
        self._cmd = hold_command()
        self._last_e = np.full(2, np.nan)
        self.failsafe = Failsafe(p.failsafe, p.max_blind_s)

    def update(self, t, meas, image) -> VelocityCommand:
        if image is not None:
            self.failsafe.frame(t, bool(image.reliable))
        if self.failsafe.tick(t) != TRACK:
            self._cmd = hold_command()       # never resend a stale command after a hold
            return self._cmd
        if image is None or not image.reliable:
            return self._cmd
        p = self.params
        psi = meas.psi
        J = model.image_jacobian(np.r_[image.eta1, image.eta2], image.z, psi, self._camera)
        e = image.chi - CHI_D
        self._last_e = e
        heading = np.array([math.cos(psi[2]), math.sin(psi[2]), 0.0])
        vz = vertical_velocity_reference(image.rho, image.rho_f, self._rho_d, self._v_hd, self._terrain)
        nu_cruise = np.r_[self._v_hd * heading + np.array([0.0, 0.0, vz]), 0.0, 0.0, 0.0]
        nu = ibvs_twist(J, e, self._gain, self._W, nu_cruise)
        v = nu[:3]
        speed = float(np.linalg.norm(v))
        if speed > p.max_speed:
            v = v * (p.max_speed / speed)
        yaw_rate = float((euler_rate_matrix(psi) @ nu[3:])[2])
        yaw_rate = max(-p.max_yaw_rate, min(p.max_yaw_rate, yaw_rate))
        self._cmd = VelocityCommand(v=v, yaw_rate=yaw_rate)
        return self._cmd

    def diagnostics(self) -> dict:
        return {"e_theta": float(self._last_e[0]), "e_r": float(self._last_e[1]),
                "failsafe_mode": self.failsafe.mode_code}

    def events(self) -> dict:
        return self.failsafe.events()
