"""Motor mixing: from collective thrust and body moments to four rotor thrusts, with PX4's airmode-like saturation handling."""

from __future__ import annotations

import math

import numpy as np

from vs_lib.vehicle.params import ROTOR_YAW_SIGN, QuadrotorParams, _floats3


# --------------------------------------------------------------------------- mixer
def _mix(f, rx, ry, yz, tmin, tmax, half_range):
    """Rotor thrust demands (4 floats, N) of the X mixer with saturation priority.

    ``f = F / 4``, ``rx = Mx / (4 a)``, ``ry = My / (4 a)``, ``yz = Mz / (4 kappa)``
    (per-rotor shares, N); ``half_range = (tmax - tmin) / 2``. Unsaturated,
    ``T = (f - rx - ry - yz, f + rx + ry - yz, f + rx - ry + yz, f - rx + ry + yz)``.
    Priority roll/pitch > collective > yaw (see :class:`Quadrotor`).
    """
    s12 = rx + ry                              # rotor 1: -s12, rotor 2: +s12
    s34 = rx - ry                              # rotor 3: +s34, rotor 4: -s34
    # roll/pitch half-span per rotor; max and min written out below (same ties and NaNs), as
    # this runs every physics step
    a12, a34 = abs(s12), abs(s34)
    s = a34 if a34 > a12 else a12              # max(|s12|, |s34|)
    if s > half_range:                         # more than the thrust range: scale, keep direction
        k = half_range / s
        s12 *= k
        s34 *= k
        s = half_range
    if f > tmax - s:                           # lower the collective to make room at the top
        f = tmax - s
    if f - s < tmin:                           # never raise it: scale roll/pitch instead
        if f <= tmin:
            f = tmin
            s12 = s34 = 0.0
        else:
            k = (f - tmin) / s
            s12 *= k
            s34 *= k
    a12, a34 = abs(s12), abs(s34)
    room_up, room_down = tmax - f - a34, f - a12 - tmin
    y_hi = room_down if room_down < room_up else room_up    # yaw gets what is left: min of the two
    room_up, room_down = tmax - f - a12, f - a34 - tmin
    y_lo = -(room_down if room_down < room_up else room_up)
    if yz > y_hi:
        yz = y_hi
    elif yz < y_lo:
        yz = y_lo
    return f - s12 - yz, f + s12 - yz, f + s34 + yz, f - s34 + yz


def mix(params: "QuadrotorParams", collective, moment_B) -> np.ndarray:
    """Rotor thrust demands (4,), N, for a collective thrust and a body moment.

    The plant's allocator (X configuration, :data:`ROTOR_LAYOUT`), with its
    saturation priority roll/pitch > collective > yaw, like PX4's allocator
    without airmode: roll/pitch torque is kept if it fits in the rotor thrust
    range, else scaled down with its direction kept; the collective is
    lowered if needed to make room at the top but never raised (so zero
    collective leaves no roll/pitch authority); the yaw torque is clipped to
    what remains. The result always lies in
    ``[rotor_thrust_min, rotor_thrust_max]``.

    Parameters
    ----------
    params : QuadrotorParams
        Vehicle (arm length, yaw moment coefficient, thrust limits).
    collective : float
        Collective thrust demand ``F``, N (after the thrust mapping).
    moment_B : array_like (3,)
        Body moment demand ``(Mx, My, Mz)``, N m.

    Returns
    -------
    ndarray (4,)
        Rotor thrust demands, N.
    """
    mx, my, mz = _floats3(moment_B)
    a = params.arm_length / math.sqrt(2.0)
    return np.array(_mix(0.25 * float(collective), 0.25 * mx / a, 0.25 * my / a,
                         0.25 * mz / params.yaw_moment_coeff, params.rotor_thrust_min, params.rotor_thrust_max,
                         0.5 * (params.rotor_thrust_max - params.rotor_thrust_min)))


def allocation_matrix(params: "QuadrotorParams") -> np.ndarray:
    """``A`` (4, 4) with ``[F, Mx, My, Mz] = A T`` for rotor thrusts ``T`` (N -> N, N m)."""
    a = params.arm_length / math.sqrt(2.0)
    k = params.yaw_moment_coeff
    return np.array([[1.0, 1.0, 1.0, 1.0], [-a, a, a, -a], [-a, a, -a, a],
                     [k * ROTOR_YAW_SIGN[0], k * ROTOR_YAW_SIGN[1], k * ROTOR_YAW_SIGN[2], k * ROTOR_YAW_SIGN[3]]])
