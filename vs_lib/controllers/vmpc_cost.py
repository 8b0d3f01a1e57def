"""The VMPC's cost as weighted least-squares residuals (Eq. 18-23, with the terminal cost of Eq. 25-28).

The stage residual weights the output error, the body rates and the thrust
deviation from hover; the terminal residual is either the paper's
``Phi_N``-weighted output error or the Riccati terminal cost of
:mod:`vs_lib.controllers.vmpc_terminal`. It sits above both the problem and
the terminal cost, which it combines.

The weights are constants of the OCP, not numbers inside its functions
(:class:`vs_lib.controllers.ocp.LeastSquaresOcp` ``constants``): the residuals
read them from ``c = [c_model (15); weights (8); terminal weights]`` (layout
below), so one compiled OCP serves every weight. ``weights = [Phi^1/2 (4);
Psi^1/2 (3); psi_c^1/2]``; the terminal weights are ``Phi_N^1/2`` (4,) for
``terminal="paper"`` and ``L^T`` (7 x 7, row by row) for ``"riccati"``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vs_lib.controllers.vmpc_problem import C_MASS, N_MODEL_CONSTANTS, VMPCParams, model_constants, output_error
from vs_lib.controllers.vmpc_terminal import (
    heading_frame_error,
    riccati_terminal_weight,
)
from vs_lib.model.unified import GRAVITY

#: Layout of the cost's part of the VMPC's constants (after the model constants).
C_SQRT_PHI = slice(N_MODEL_CONSTANTS, N_MODEL_CONSTANTS + 4)
C_SQRT_PSI = slice(N_MODEL_CONSTANTS + 4, N_MODEL_CONSTANTS + 7)
C_SQRT_PSI_C = N_MODEL_CONSTANTS + 7
C_TERMINAL = N_MODEL_CONSTANTS + 8          # the terminal weights start here
#: Size of the Riccati terminal's error (:func:`vs_lib.controllers.vmpc_terminal.heading_frame_error`).
N_HEADING_ERROR = 7


def vmpc_constants(params: VMPCParams, scenario) -> np.ndarray:
    """The VMPC's constants ``c`` (see the module docstring): the model's, then the weights.

    Returns
    -------
    ndarray (27,) for ``terminal="paper"``, (72,) for ``"riccati"``.
    """
    if params.terminal == "riccati":
        _, _, info = riccati_terminal_weight(params, scenario)
        term = np.asarray(info.L.T, float).ravel()
    else:
        term = np.sqrt(np.asarray(params.phi_N if params.phi_N is not None else params.phi, float))
    return np.concatenate([model_constants(scenario), np.sqrt(np.asarray(params.phi, float)),
                           np.sqrt(np.asarray(params.psi, float)), [math.sqrt(params.psi_c)], term])


def vmpc_stage_residual(x, u, p, c):
    """``[Phi^1/2 (x_o - x_od); Psi^1/2 omega; psi_c^1/2 (c - m g)/(m g)]`` (8, 1) on CasADi symbols (Eq. 20)."""
    mg = c[C_MASS] * GRAVITY
    return ca.vertcat(c[C_SQRT_PHI] * output_error(x, p), c[C_SQRT_PSI] * u[0:3],
                      c[C_SQRT_PSI_C] * (u[3] - mg) / mg)


def vmpc_terminal_residual(terminal: str):
    """The terminal residual ``r_N(x, p, c)`` of a terminal cost (``"paper"``: Eq. 22; ``"riccati"``: ``L^T e``)."""
    if terminal == "riccati":
        n = N_HEADING_ERROR

        def riccati(x, p, c):
            Lt = ca.reshape(ca.DM(c[C_TERMINAL:]) if isinstance(c, np.ndarray) else c[C_TERMINAL:], n, n).T
            return ca.mtimes(Lt, heading_frame_error(x, p, GRAVITY))

        return riccati

    def paper(x, p, c):
        return c[C_TERMINAL:C_TERMINAL + 4] * output_error(x, p)

    return paper


def vmpc_residuals(params: VMPCParams, scenario):
    """The weighted stage and terminal residuals of the VMPC with its numbers, ``(r(x, u, p), r_N(x, p))``.

    Stage: ``[Phi^1/2 (x_o - x_od); Psi^1/2 omega; psi_c^1/2 (c - m g)/(m g)]``.
    Terminal: ``Phi_N^1/2 (x_o - x_od)`` (``terminal="paper"``) or
    ``L^T e`` (``"riccati"``, :func:`vs_lib.controllers.vmpc_terminal.riccati_terminal_weight`).
    """
    c = vmpc_constants(params, scenario)
    terminal = vmpc_terminal_residual(params.terminal)
    return (lambda x, u, p: vmpc_stage_residual(x, u, p, c)), (lambda x, p: terminal(x, p, c))
