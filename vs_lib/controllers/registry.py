"""One registry of the controllers by name: ``make(name)`` builds a fresh controller."""

from __future__ import annotations

from vs_lib.controllers.ground_truth import GroundTruthController, HoverController


def _ibvs():
    from vs_lib.controllers.ibvs import IBVSController
    return IBVSController()


def _ibvs_mpc():
    from vs_lib.controllers.ibvs_mpc import IBVSMPCController
    return IBVSMPCController()


def _vmpc(prediction):
    def make():
        from vs_lib.controllers.vmpc import VMPCController
        return VMPCController(prediction=prediction)
    return make


_REGISTRY = {
    "eskf-vmpc": _vmpc(False),
    "eskf-pre-vmpc": _vmpc(True),
    "truth": GroundTruthController,
    "hover": HoverController,
    "ibvs": _ibvs,
    "ibvs-mpc": _ibvs_mpc,
}


def names() -> list[str]:
    """The controller names :func:`make` knows."""
    return sorted(_REGISTRY)


def register(name: str, factory) -> None:
    """Make ``factory()`` reachable as ``simulate.run(scenario, name)``."""
    _REGISTRY[name] = factory


def make(name: str):
    """A fresh controller by name."""
    try:
        return _REGISTRY[name]()
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(names())}") from None
