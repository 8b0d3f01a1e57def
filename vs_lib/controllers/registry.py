"""One way to build a controller: a typed :class:`ControllerSpec` and :func:`make_controller`.

The CLI, the study (:class:`vs_lib.study.Method`), the design studio
(:class:`vs_lib.widgets.studio.StudioConfig`), the runner (a name given to
:func:`vs_lib.sim.run`) and the notebooks all build their controllers here.

Names (:func:`names`): ``"ibvs"``, ``"ibvs-mpc"``, ``"eskf-vmpc"``,
``"eskf-pre-vmpc"`` (the paper's four methods), ``"truth"`` and ``"hover"``
(reference controllers); :func:`register` adds more.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from vs_lib.controllers.ground_truth import GroundTruthController, HoverController
from vs_lib.controllers.ibvs import IBVSController, IBVSParams
from vs_lib.controllers.ibvs_mpc import IBVSMPCController, IBVSMPCParams
from vs_lib.controllers.protocol import Controller
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.estimation.eskf import ESKFParams

#: The two controllers that run the VMPC (and so take ``vmpc`` and ``eskf`` parameters).
VMPC_NAMES = ("eskf-vmpc", "eskf-pre-vmpc")


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """A controller by name, with the parameters it is built with.

    Attributes
    ----------
    name : str
        One of :func:`names`.
    ibvs : IBVSParams or None
        For ``"ibvs"``; None: ``IBVSParams()``.
    ibvs_mpc : IBVSMPCParams or None
        For ``"ibvs-mpc"``; None: ``IBVSMPCParams()`` (Table II/III).
    vmpc : VMPCParams or None
        For the two VMPC controllers; None: ``VMPCParams()`` (Table II/III).
    eskf : ESKFParams or None
        The estimator of the two VMPC controllers (Eq. 12-17); None: ``ESKFParams()``.
    """

    name: str
    ibvs: IBVSParams | None = None
    ibvs_mpc: IBVSMPCParams | None = None
    vmpc: VMPCParams | None = None
    eskf: ESKFParams | None = None

    def __post_init__(self):
        if self.name not in _REGISTRY:
            raise ValueError(f"ControllerSpec.name must be one of {names()}, got {self.name!r}")
        for field, cls, owners in (("ibvs", IBVSParams, ("ibvs",)), ("ibvs_mpc", IBVSMPCParams, ("ibvs-mpc",)),
                                   ("vmpc", VMPCParams, VMPC_NAMES), ("eskf", ESKFParams, VMPC_NAMES)):
            value = getattr(self, field)
            if value is None:
                continue
            if not isinstance(value, cls):
                raise ValueError(f"ControllerSpec.{field} must be None or a {cls.__name__}, "
                                 f"got {type(value).__name__}")
            if self.name not in owners:
                raise ValueError(f"ControllerSpec.{field} applies to {' and '.join(owners)} only; "
                                 f"{self.name!r} does not take it")


def _vmpc(spec: ControllerSpec) -> VMPCController:
    return VMPCController(prediction=spec.name == "eskf-pre-vmpc", params=spec.vmpc, eskf_params=spec.eskf)


_REGISTRY: dict[str, Callable[[ControllerSpec], Controller]] = {
    "eskf-vmpc": _vmpc,
    "eskf-pre-vmpc": _vmpc,
    "truth": lambda spec: GroundTruthController(),
    "hover": lambda spec: HoverController(),
    "ibvs": lambda spec: IBVSController(spec.ibvs),
    "ibvs-mpc": lambda spec: IBVSMPCController(spec.ibvs_mpc),
}


def names() -> list[str]:
    """The controller names :func:`make_controller` knows, sorted."""
    return sorted(_REGISTRY)


def register(name: str, factory: Callable[[ControllerSpec], Controller]) -> None:
    """Make ``factory(spec)`` reachable as ``make_controller(name)`` and ``sim.run(scenario, name)``."""
    if not (isinstance(name, str) and name):
        raise ValueError(f"register: name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise ValueError(f"register: factory must be callable as factory(spec), got {type(factory).__name__}")
    _REGISTRY[name] = factory


def make_controller(spec: ControllerSpec | str) -> Controller:
    """A fresh controller from its specification (or from a bare name, with default parameters).

    Parameters
    ----------
    spec : ControllerSpec or str
        What to build; a name is ``ControllerSpec(name)``.

    Raises
    ------
    ValueError
        For an unknown name (listing the known ones) or parameters that do not fit the controller.
    """
    if isinstance(spec, str):
        spec = ControllerSpec(spec)
    if not isinstance(spec, ControllerSpec):
        raise ValueError(f"make_controller: spec must be a ControllerSpec or a name of {names()}, "
                         f"got {type(spec).__name__}")
    return _REGISTRY[spec.name](spec)
