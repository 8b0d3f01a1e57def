"""The design studio's configuration: one frozen set-up of a mission (method, scenario, VMPC and ESKF parameters, seed).

Below both the studio's panels (:mod:`vs_lib.widgets.studio`, which names these too) and
its figures (:mod:`vs_lib.widgets.studio_figures`), which read it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vs_lib import sim
from vs_lib.controllers.registry import VMPC_NAMES, ControllerSpec, make_controller
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.estimation.eskf import ESKFParams
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


#: Methods the studio can fly (names of vs_lib.controllers).
METHODS = ("eskf-pre-vmpc", "eskf-vmpc", "ibvs-mpc", "ibvs")


def default_scenario() -> "scenarios.Scenario":
    """The studio's mission: the paper's simulation set-up on the first two track segments
    (level, then 8 deg uphill), starting 0.3 m beside the pipe, 12 s."""
    return scenarios.paper_sim(pipeline=Pipeline.paper_sim_track(2), start_lateral=0.3, t_max=12.0,
                               name="studio: paper-sim, 2 segments")


@dataclasses.dataclass(frozen=True)
class StudioConfig:
    """One configuration of the whole loop.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    scenario : vs_lib.sim.scenarios.Scenario
    vmpc : VMPCParams
        Used by the two VMPC methods.
    eskf : ESKFParams
        Used by the two VMPC methods' estimator.
    seed : int
        Seed of the run (>= 0).
    """

    method: str = "eskf-pre-vmpc"
    scenario: object = dataclasses.field(default_factory=default_scenario)
    vmpc: VMPCParams = VMPCParams()
    eskf: ESKFParams = ESKFParams()
    seed: int = 0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"StudioConfig.method must be one of {METHODS}, got {self.method!r}")
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise ValueError(f"StudioConfig.seed must be an integer >= 0, got {self.seed!r}")
        for field, cls in (("scenario", scenarios.Scenario), ("vmpc", VMPCParams), ("eskf", ESKFParams)):
            if not isinstance(getattr(self, field), cls):
                raise ValueError(f"StudioConfig.{field} must be a {cls.__name__}, "
                                 f"got {type(getattr(self, field)).__name__}")

    def controller_spec(self) -> ControllerSpec:
        """The :class:`~vs_lib.controllers.ControllerSpec` of :attr:`method` with these parameters."""
        if self.method in VMPC_NAMES:
            return ControllerSpec(self.method, vmpc=self.vmpc, eskf=self.eskf)
        return ControllerSpec(self.method)

    def run(self, progress=None):
        """Fly the mission (:func:`vs_lib.sim.runner.run`)."""
        return sim.run(self.scenario, make_controller(self.controller_spec()), seed=int(self.seed), progress=progress)
