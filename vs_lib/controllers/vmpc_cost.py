"""The VMPC's cost as weighted least-squares residuals (Eq. 18-23, with the terminal cost of Eq. 25-28).

The stage residual weights the output error, the body rates and the thrust
deviation from hover; the terminal residual is either the paper's
``Phi_N``-weighted output error or the Riccati terminal cost of
:mod:`vs_lib.controllers.vmpc_terminal`. It sits above both the problem and
the terminal cost, which it combines.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vs_lib.controllers.vmpc_problem import VMPCParams, output_error
from vs_lib.controllers.vmpc_terminal import (
    heading_frame_error,
    riccati_terminal_weight,
)
from vs_lib.model.unified import GRAVITY


def vmpc_residuals(params: VMPCParams, scenario):
    """The weighted stage and terminal residuals of the VMPC, ``(r(x, u, p), r_N(x, p))``.

    Stage: ``[Phi^1/2 (x_o - x_od); Psi^1/2 omega; psi_c^1/2 (c - m g)/(m g)]``.
    Terminal: ``Phi_N^1/2 (x_o - x_od)`` (``terminal="paper"``) or
    ``L^T e`` (``"riccati"``, :func:`vs_lib.controllers.vmpc_terminal.riccati_terminal_weight`).
    """
    m, g = scenario.vehicle.mass, GRAVITY
    sphi = np.sqrt(np.asarray(params.phi, float))
    spsi = np.sqrt(np.asarray(params.psi, float))
    spc = math.sqrt(params.psi_c)

    def stage(x, u, p):
        return ca.vertcat(sphi * output_error(x, p), spsi * u[0:3], spc * (u[3] - m * g) / (m * g))

    if params.terminal == "riccati":
        _, _, info = riccati_terminal_weight(params, scenario)
        Lt = ca.DM(info.L.T)

        def terminal(x, p):
            return ca.mtimes(Lt, heading_frame_error(x, p, g))
    else:
        sphiN = np.sqrt(np.asarray(params.phi_N if params.phi_N is not None else params.phi, float))

        def terminal(x, p):
            return sphiN * output_error(x, p)

    return stage, terminal
