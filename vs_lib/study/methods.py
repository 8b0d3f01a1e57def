"""Method specifications of the study: which controller, which weights, which noise, which ESKF tuning."""

from __future__ import annotations

import dataclasses
import math

from vs_lib.controllers.ibvs_mpc import IBVSMPCParams
from vs_lib.controllers.registry import VMPC_NAMES, ControllerSpec, names
from vs_lib.controllers.vmpc_problem import AGGRESSIVE, CONSERVATIVE, VMPCParams
from vs_lib.estimation.eskf import TUNING_STEP_SCALED, TUNINGS, tuning
from vs_lib.sensing.sensors import NOISE_ON_STATE, NOISE_PLACEMENTS, MeasurementNoise

#: Weight settings a :class:`Method` may name: Table III's two (simulation scale) and
#: Table II(b) column R (small vehicle); None: the controller's default.
WEIGHT_SETTINGS = ("aggressive", "conservative", "real")


@dataclasses.dataclass(frozen=True)
class Method:
    """A controller with its settings, as one row of a results table.

    Attributes
    ----------
    label : str
        Row label, e.g. ``"ESKF-PRE-VMPC(0.001)"``.
    controller : str
        A name of :func:`vs_lib.controllers.names`.
    weights : str or None
        One of :data:`WEIGHT_SETTINGS` for the MPC controllers (``Phi``'s
        ``(phi_theta, phi_r)`` of Table III, or the whole ``Phi`` of Table II(b)
        column R); None: the controller's default. IBVS has no weights and must
        have None.
    sigma2 : float or None
        Variance of the measurement noise added for this method (the paper adds
        ``N(0, sigma^2 I)`` for the ESKF methods only); None: none.
    noise : str
        Where that noise goes (:data:`vs_lib.sensing.sensors.NOISE_PLACEMENTS`):
        ``"state"``, the paper's placement (measured velocity and Euler
        angles), or ``"state+chi"`` (on ``chi`` too, a robustness case).
    eskf_tuning : str or None
        The ESKF preset of the two VMPC methods (:data:`vs_lib.estimation.eskf.TUNINGS`);
        None: ``ESKFParams()`` (the as-printed numbers). Must be None for IBVS
        and IBVS-MPC, which run no filter.
    """

    label: str
    controller: str
    weights: str | None = None
    sigma2: float | None = None
    noise: str = NOISE_ON_STATE
    eskf_tuning: str | None = None

    def __post_init__(self):

        if self.controller not in names():
            raise ValueError(f"Method.controller must be one of {names()}, got {self.controller!r}")
        if self.weights is not None:
            if self.weights not in WEIGHT_SETTINGS:
                raise ValueError(f"Method.weights must be None or one of {WEIGHT_SETTINGS}, got {self.weights!r}")
            if self.controller not in ("ibvs-mpc", "eskf-vmpc", "eskf-pre-vmpc"):
                raise ValueError(f"Method.weights applies to the MPC controllers only; {self.controller!r} has none")
            if self.controller == "ibvs-mpc" and self.weights == "real":
                raise ValueError("Method.weights='real' (Table II(b) column R) is defined for the VMPC only")
        if self.sigma2 is not None and not (math.isfinite(self.sigma2) and self.sigma2 >= 0):
            raise ValueError(f"Method.sigma2 must be None or a variance >= 0, got {self.sigma2!r}")
        if self.noise not in NOISE_PLACEMENTS:
            raise ValueError(f"Method.noise must be one of {NOISE_PLACEMENTS}, got {self.noise!r}")
        if self.eskf_tuning is not None:
            if self.eskf_tuning not in TUNINGS:
                raise ValueError(f"Method.eskf_tuning must be None or one of {TUNINGS}, got {self.eskf_tuning!r}")
            if self.controller not in ("eskf-vmpc", "eskf-pre-vmpc"):
                raise ValueError(f"Method.eskf_tuning applies to the ESKF controllers only; "
                                 f"{self.controller!r} runs no filter")

    def eskf_params(self, scenario):
        """The :class:`~vs_lib.estimation.eskf.ESKFParams` of :attr:`eskf_tuning` for ``scenario``'s rates, or None.

        ESKF-PRE steps at the state rate, the frames-only ESKF once per frame
        (what ``"step-scaled"`` scales against the frame period).
        """
        if self.eskf_tuning is None:
            return None
        if self.eskf_tuning != TUNING_STEP_SCALED:      # the other presets do not depend on the rates
            return tuning(self.eskf_tuning, 1.0, 1.0)
        frame = 1.0 / scenario.camera_sensor.rate_hz
        step = 1.0 / scenario.state_sensor.rate_hz if self.controller == "eskf-pre-vmpc" else frame
        return tuning(self.eskf_tuning, step, frame)

    def controller_spec(self, scenario=None) -> ControllerSpec:
        """The :class:`~vs_lib.controllers.ControllerSpec` of these settings (build it with
        :func:`vs_lib.controllers.make_controller`).

        ``scenario`` gives the rates that the ``"step-scaled"`` tuning needs
        (the other tunings and settings do not use it).
        """
        if self.eskf_tuning == TUNING_STEP_SCALED and scenario is None:
            raise ValueError("Method.controller_spec: eskf_tuning='step-scaled' needs the scenario (its rates)")
        eskf_params = self.eskf_params(scenario) if self.eskf_tuning is not None else None
        if self.controller == "ibvs-mpc" and self.weights is not None:
            phi = AGGRESSIVE if self.weights == "aggressive" else CONSERVATIVE
            return ControllerSpec(self.controller, ibvs_mpc=IBVSMPCParams(phi=phi))
        if self.controller not in VMPC_NAMES or (self.weights is None and eskf_params is None):
            return ControllerSpec(self.controller)
        if self.weights is None:
            vmpc = VMPCParams()
        else:
            vmpc = VMPCParams.paper_real() if self.weights == "real" else VMPCParams.with_weights(self.weights)
        return ControllerSpec(self.controller, vmpc=vmpc, eskf=eskf_params)


def with_noise(scenario, sigma2: float | None, placement: str = NOISE_ON_STATE):
    """``scenario`` with the added measurement noise ``N(0, sigma2 I)`` placed as ``placement`` says.

    ``placement`` is ``"state"`` (the paper's: the measured velocity and Euler
    angles) or ``"state+chi"`` (on ``chi`` too); see
    :class:`vs_lib.sensing.sensors.MeasurementNoise`. It replaces the scenario's
    ``added_noise``; the sensors' own settings stay. None leaves the scenario
    as it is.
    """
    if sigma2 is None:
        return scenario
    if not (isinstance(sigma2, (int, float)) and math.isfinite(sigma2) and sigma2 >= 0):
        raise ValueError(f"sigma2 must be None or a variance >= 0, got {sigma2!r}")
    return scenario.replace(added_noise=MeasurementNoise(float(sigma2), placement))
