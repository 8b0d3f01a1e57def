"""vs-workbook: disturbance-aware predictive visual servoing (ESKF-PRE-VMPC) of a pipeline-inspection quadrotor.

The package is a house of layers; each imports only the layers below it
(a test holds it to that, see ``[tool.importlinter]`` in ``pyproject.toml``)::

    teaching   widgets            exercises; interactive panels
    study                         the paper's comparison: methods, sweeps, verdicts, figures
    plots                         one style, one module per topic
    sim                           scenarios, the runner, its log and metrics
    analysis                      estimate errors, stability checks
    controllers                   IBVS, IBVS-MPC, the OCP, the VMPC, the terrain law, one registry
    estimation                    the ESKF and the feature estimator
    sensing                       sensors, silhouette, renderer, detector
    vehicle                       parameters, mixer, plant, autopilot, commands
    world                         the pipeline track and its terrain, wind
    derivation                    SymPy model, code generator, model report (development time)
    model                         the generated model, state indices, geometry, camera, features
    validation                    the checks every parameter class shares

The names a notebook needs most are reachable from here (imported on first
use, so that ``import vs_lib.model`` stays light):

>>> import vs_lib
>>> res = vs_lib.run(vs_lib.paper_sim(), vs_lib.make_controller("eskf-pre-vmpc"))  # doctest: +SKIP
"""

from __future__ import annotations

import importlib

#: Facade name -> the module that defines it.
_FACADE = {
    "Scenario": "vs_lib.sim.scenarios",
    "paper_sim": "vs_lib.sim.scenarios",
    "paper_real": "vs_lib.sim.scenarios",
    "run": "vs_lib.sim.runner",
    "Result": "vs_lib.sim.log",
    "ControllerSpec": "vs_lib.controllers.registry",
    "make_controller": "vs_lib.controllers.registry",
    "IBVSController": "vs_lib.controllers.ibvs",
    "IBVSMPCController": "vs_lib.controllers.ibvs_mpc",
    "VMPCController": "vs_lib.controllers.vmpc",
    "VMPCParams": "vs_lib.controllers.vmpc_problem",
    "ESKFParams": "vs_lib.estimation.eskf",
    "Pipeline": "vs_lib.world.pipeline",
    "Segment": "vs_lib.world.pipeline",
    "Camera": "vs_lib.model.camera",
}

__all__ = sorted(_FACADE)


def __getattr__(name: str):
    try:
        module = _FACADE[name]
    except KeyError:
        raise AttributeError(f"module 'vs_lib' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_FACADE))
