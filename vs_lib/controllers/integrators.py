"""The prediction models' integrator: one RK4 step, and the same step with its sensitivities (CasADi symbols)."""

from __future__ import annotations

import casadi as ca


def rk4(f, x, u, p, h):
    """One RK4 step of ``x_dot = f(x, u, p)`` over ``h`` (works on CasADi symbols)."""
    k1 = f(x, u, p)
    k2 = f(x + 0.5 * h * k1, u, p)
    k3 = f(x + 0.5 * h * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_sensitivities(f, x, u, p, h):
    """One RK4 step and its Jacobians, ``(x_next (nx,1), A = dx_next/dx (nx,nx), B = dx_next/du (nx,nu))``.

    The Jacobians are propagated through the four stages with the chain rule
    (``dk_i/dz = J_f(x_i) (dx_i/dz)`` for ``z = (x, u)``) from the continuous
    Jacobian ``J_f = d f / d(x, u)``: the same numbers as differentiating the
    whole step, in about 40 % of the instructions for the VMPC's model (the
    step is the bulk of a real-time iteration).

    Parameters
    ----------
    f : callable
        ``f(x, u, p) -> x_dot`` on CasADi SX symbols.
    x : casadi.SX (nx, 1)
    u : casadi.SX (nu, 1)
    p : casadi.SX
        Parameters of ``f``.
    h : casadi.SX or float
        Step, s.
    """
    nx, nu = x.shape[0], u.shape[0]
    xs, us = ca.SX.sym("xs", nx), ca.SX.sym("us", nu)
    xdot = f(xs, us, p)
    fz = ca.Function("f_and_jacobian", [xs, us, p], [xdot, ca.jacobian(xdot, ca.vertcat(xs, us))])
    dx_dz = ca.horzcat(ca.SX.eye(nx), ca.SX(nx, nu))           # d x / d z at the first stage
    du_dz = ca.horzcat(ca.SX(nu, nx), ca.SX.eye(nu))

    def stage(xi, dxi_dz):
        k, J = fz(xi, u, p)
        return k, ca.mtimes(J, ca.vertcat(dxi_dz, du_dz))

    k1, D1 = stage(x, dx_dz)
    k2, D2 = stage(x + 0.5 * h * k1, dx_dz + 0.5 * h * D1)
    k3, D3 = stage(x + 0.5 * h * k2, dx_dz + 0.5 * h * D2)
    k4, D4 = stage(x + h * k3, dx_dz + h * D3)
    x_next = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    D = dx_dz + h / 6.0 * (D1 + 2 * D2 + 2 * D3 + D4)
    return x_next, D[:, :nx], D[:, nx:]
