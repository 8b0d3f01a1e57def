"""The physics step and the velocity autopilot's update as one CasADi SX function, compiled to C (same floats as Python).

:class:`vs_lib.vehicle.plant.Quadrotor` calls :func:`substep_function` on
arrays bound once (``Function.buffer``) when the system has a C compiler
(:func:`vs_lib.model.compile_cache.compiled`, cached on disk by source hash,
built with ``-ffp-contract=off``): :meth:`~vs_lib.vehicle.plant.Quadrotor.step`
(the autopilot not due) and :meth:`~vs_lib.vehicle.plant.Quadrotor.step_velocity`
(the autopilot's update on the plant's state, then the step under its
command), about 2 us a call where the Python code takes about 20 us for the
step and 6 us for the autopilot plus the state's hand-over. The readable
Python code (:func:`vs_lib.vehicle.plant.step_floats`,
:meth:`vs_lib.vehicle.autopilot.VelocityAutopilot.command`,
:func:`vs_lib.vehicle.plant.step_velocity`) is the reference and the path
without a compiler; CasADi's virtual machine is not used here, as it would be
slower than the Python floats.

**Same floats.** Every expression below is the Python one, operation for
operation and in Python's left-to-right order (built with CasADi's on-the-fly
simplifications off, :func:`literal_sx`), with no fused multiply-adds, so the
compiled code gives the bits that the Python gives
(``tests/test_plant_compiled.py`` checks it, signed zeros and NaN included):

* each Python branch is a :func:`_select` on the very same comparison (so a
  NaN takes the branch Python's comparison gives it, never ``fmin``/``fmax``);
  ``casadi.if_else`` alone adds the two "if_else_zero" terms, which turns a
  selected ``-0.0`` into ``+0.0``; :func:`_select` puts the sign back;
* Python's floored ``%`` (:func:`_wrap_pi`) is C's ``fmod`` plus the divisor
  when the remainder is negative (and ``+0.0`` for a zero remainder);
* ``math.hypot`` is CPython's own algorithm (``vector_norm`` of
  ``Modules/mathmodule.c`` in 3.10 and 3.11, :func:`_hypot`), not C's
  ``hypot``, which differs in the last bit for about 1 input pair in 500.
  On other Python versions :data:`HYPOT_MATCHES` is False and the autopilot
  stays in Python (the step is still compiled);
* ``sqrt``, ``sin``, ``cos``, ``atan2`` are the C library's, as in CPython.

Where Python raises (``math.cos`` of an infinite angle, a zero quaternion
norm) the C code gives inf or NaN instead, which the simulator's finite-state
check ends the mission on ("non-finite state") at the next tick.

Layouts: the plant state ``x`` (:data:`N_X`) is
``[p (3); v (3); q (w, x, y, z) (4); omega (3); rotor thrusts (4); rate integrator (3); omega_prev (3)]``,
the step's input ``u`` (:data:`N_U`) ``[c_cmd; omega_cmd (3); wind_W (3)]``,
its constants the tuple of :attr:`Quadrotor._constants` (:data:`N_CP`, the
drag flag as 1.0 or 0.0). The autopilot's own input (:data:`N_A`, of
:func:`autopilot_expr`) is
``[v_cmd_W (3); yaw_rate_cmd; v (3); R (9, row-major); dt; integrator (3); yaw_sp; has_yaw_sp]``,
its constants :attr:`VelocityAutopilot.compiled_constants` (:data:`N_CA`),
its output (:data:`N_AO`) ``[c_cmd; omega_cmd (3); integrator (3); yaw_sp]``;
the substep's autopilot input (:data:`N_AV`) is
``[due; v_cmd_W (3); yaw_rate_cmd; dt; integrator (3); yaw_sp; has_yaw_sp]``
(see :func:`substep_expr`).
"""

from __future__ import annotations

import contextlib
import math
import sys

import casadi as ca

from vs_lib.model.compile_cache import DEFAULT_FLAGS, compiled, find_compiler

#: Offsets in the plant state ``x``.
X_P, X_V, X_Q, X_W, X_T, X_I, X_WP = 0, 3, 6, 10, 13, 17, 20
N_X = 23
#: Offsets in the step's input ``u``: the collective, the body-rate command, the wind.
U_C, U_OMEGA, U_WIND = 0, 1, 4
N_U = 7
N_CP = 37
N_A = 22
N_CA = 20
N_AO = 8
N_AV = 11
#: Compiler flags: no contraction into fused multiply-adds (Python rounds every product).
FLAGS = (*DEFAULT_FLAGS, "-ffp-contract=off")
#: Whether :func:`_hypot` is this Python's ``math.hypot`` (CPython 3.10 and 3.11's algorithm).
HYPOT_MATCHES = sys.implementation.name == "cpython" and sys.version_info[:2] in ((3, 10), (3, 11))

#: ``ldexp(1.0, 27) + 1.0``, Veltkamp's split constant in CPython's ``vector_norm``.
_T27 = 134217729.0


# --------------------------------------------------------------------------- exact Python semantics
def _select(c, x, y):
    """``x if c else y`` on SX, to the bit: a selected ``-0.0`` stays ``-0.0`` (``if_else`` alone gives ``+0.0``)."""
    return ca.copysign(ca.if_else(c, x, y), ca.if_else(c, ca.copysign(1.0, x), ca.copysign(1.0, y)))


def _clip_elif(x, lo, hi):
    """``if x > hi: x = hi`` / ``elif x < lo: x = lo`` (NaN stays NaN)."""
    return _select(x > hi, hi, _select(x < lo, lo, x))


def _clip(x, lo, hi):
    """:func:`vs_lib.vehicle.autopilot._clip`: ``if lo > x: x = lo``, then ``if hi < x: x = hi``."""
    x = _select(lo > x, lo, x)
    return _select(hi < x, hi, x)


def _wrap_pi(a):
    """:func:`vs_lib.vehicle.plant._wrap_pi`: ``(a + pi) % (2 pi) - pi`` with Python's floored ``%``."""
    two_pi = 2.0 * math.pi
    r = ca.fmod(a + math.pi, two_pi)
    r = _select(r < 0.0, r + two_pi, _select(r == 0.0, 0.0, r))     # divisor > 0: the sign of the divisor
    return r - math.pi


def _split(x):
    """Veltkamp's split ``x = hi + lo`` (hi with 26 bits), as ``vector_norm`` writes it."""
    t = x * _T27
    hi = t - (t - x)
    return hi, x - hi


def _add_exact(csum, frac, x):
    """``csum += x`` with the rounding error added to ``frac`` (``vector_norm``'s compensated sum)."""
    oldcsum = csum
    csum = csum + x
    return csum, frac + ((oldcsum - csum) + x)


def _hypot(x, y):
    """CPython 3.10/3.11's ``math.hypot(x, y)`` on SX (``vector_norm`` of ``Modules/mathmodule.c``, step for step).

    The scale ``ldexp(1, -max_e)`` of ``frexp(max)`` is found as a power of two
    from ``log`` and corrected by a factor 2 either way (exact); maxima below
    ``2**-1024`` take CPython's other branch (divide by the maximum).
    """
    ax, ay = ca.fabs(x), ca.fabs(y)
    mx = _select(ax > 0.0, ax, 0.0)
    mx = _select(ay > mx, ay, mx)
    e = ca.floor(ca.log(mx) / math.log(2.0)) + 1.0
    scale = 2.0 ** (-e)
    scale = _select(mx * scale >= 1.0, 0.5 * scale, _select(mx * scale < 0.5, 2.0 * scale, scale))
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for v in (ax, ay):
        hi, lo = _split(v * scale)
        csum, frac1 = _add_exact(csum, frac1, hi * hi)
        csum, frac2 = _add_exact(csum, frac2, 2.0 * hi * lo)
        frac3 = frac3 + lo * lo
    h = ca.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    hi, lo = _split(h)
    csum, frac1 = _add_exact(csum, frac1, -hi * hi)
    csum, frac2 = _add_exact(csum, frac2, -2.0 * hi * lo)
    csum, frac3 = _add_exact(csum, frac3, -lo * lo)
    normal = (h + (csum - 1.0 + (frac1 + frac2 + frac3)) / (2.0 * h)) / scale
    csum, frac1 = 1.0, 0.0                             # max_e < -1023: divide by the maximum
    for v in (ax, ay):
        q = v / mx
        csum, frac1 = _add_exact(csum, frac1, q * q)
    tiny = mx * ca.sqrt(csum - 1.0 + frac1)
    r = _select(mx < 2.0 ** -1024, tiny, normal)
    r = _select(mx == 0.0, mx, r)
    r = _select(ca.logic_or(ax != ax, ay != ay), math.nan, r)     # noqa: PLR0124 (x != x: x is NaN, on SX)
    return _select(mx == math.inf, mx, r)


# --------------------------------------------------------------------------- plant
def rot_from_quat(qw, qx, qy, qz):
    """Rotation matrix ``R_WB`` of a unit quaternion as a nested tuple (row-major): of floats or of SX alike."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return ((1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
            (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
            (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)))


def motor_lag_wrench(d, T, mean, decay, a, kappa):
    """Step 4 of the plant: ``(T_next (4), Fz, Mx, My, Mz)`` of floats or of SX alike.

    The motor lag, exact for the held demands ``d`` (4, N) from the thrusts ``T``
    (4, N): ``T_next = d + (T - d) decay``; the wrench (N, N m) from the step-mean
    thrusts ``d + (T - d) mean``, ``a`` the arm's projection (m), ``kappa`` the
    yaw-moment coefficient (m).
    """
    d1, d2, d3, d4 = d
    T1, T2, T3, T4 = T
    m1 = d1 + (T1 - d1) * mean
    m2 = d2 + (T2 - d2) * mean
    m3 = d3 + (T3 - d3) * mean
    m4 = d4 + (T4 - d4) * mean
    T_next = (d1 + (T1 - d1) * decay, d2 + (T2 - d2) * decay, d3 + (T3 - d3) * decay, d4 + (T4 - d4) * decay)
    return (T_next, m1 + m2 + m3 + m4, a * (-m1 + m2 + m3 - m4), a * (-m1 + m2 - m3 + m4),
            kappa * (-m1 - m2 + m3 + m4))


def rates_step(w, M, J, dt_iJ):
    """Step 6a: the next body rates (3, rad/s) of ``J w_dot = M - w x J w`` by explicit Euler; floats or SX.

    ``w`` (3, rad/s), ``M`` (3, N m), ``J`` (3, kg m^2, diagonal), ``dt_iJ`` (3): ``dt / J``.
    """
    wx, wy, wz = w
    hx, hy, hz = J[0] * wx, J[1] * wy, J[2] * wz
    return (wx + dt_iJ[0] * (M[0] - (wy * hz - wz * hy)),
            wy + dt_iJ[1] * (M[1] - (wz * hx - wx * hz)),
            wz + dt_iJ[2] * (M[2] - (wx * hy - wy * hx)))


def quat_times(qw, qx, qy, qz, cw, bx, by, bz):
    """The quaternion product ``q (x) (cw, bx, by, bz)`` (4,), floats or SX (step 6b, before renormalising)."""
    return (qw * cw - qx * bx - qy * by - qz * bz,
            qw * bx + qx * cw + qy * bz - qz * by,
            qw * by - qx * bz + qy * cw + qz * bx,
            qw * bz + qx * by - qy * bx + qz * cw)


def thrust_accel(q, r, ft, g):
    """Steps 5/6c: ``(ax, ay, az)`` (m/s^2) of the specific thrust ``ft`` along the mean body z of the
    attitudes ``q`` (old) and ``r`` (new) (quaternions, 4 each), minus gravity ``g``; floats or SX."""
    qw, qx, qy, qz = q
    rw, rx, ry, rz = r
    zx = (qx * qz + qw * qy) + (rx * rz + rw * ry)        # (b3_old + b3_new) / 2
    zy = (qy * qz - qw * qx) + (ry * rz - rw * rx)
    zz = 1.0 - (qx * qx + qy * qy) - (rx * rx + ry * ry)
    return ft * zx, ft * zy, ft * zz - g


def drag_accel(R, av, neg_kdrag, inv_m):
    """The rotor drag's acceleration in W (3, m/s^2): ``R diag(-k) R^T av / m``; floats or SX.

    ``R`` the nested rows of ``R_WB`` (:func:`rot_from_quat`), ``av`` the air-relative
    velocity in W (3, m/s), ``neg_kdrag`` the drag coefficients negated (3, N s/m), ``inv_m`` 1/kg.
    """
    (R00, R01, R02), (R10, R11, R12), (R20, R21, R22) = R
    avx, avy, avz = av
    fbx = neg_kdrag[0] * (R00 * avx + R10 * avy + R20 * avz) * inv_m
    fby = neg_kdrag[1] * (R01 * avx + R11 * avy + R21 * avz) * inv_m
    fbz = neg_kdrag[2] * (R02 * avx + R12 * avy + R22 * avz) * inv_m
    return (R00 * fbx + R01 * fby + R02 * fbz, R10 * fbx + R11 * fby + R12 * fbz, R20 * fbx + R21 * fby + R22 * fbz)


def _mix(f, rx, ry, yz, tmin, tmax, half_range):
    """:func:`vs_lib.vehicle.mixer._mix` on SX: four rotor thrust demands, N."""
    s12 = rx + ry
    s34 = rx - ry
    a12, a34 = ca.fabs(s12), ca.fabs(s34)
    s = _select(a34 > a12, a34, a12)
    big = s > half_range
    k = half_range / s
    s12 = _select(big, s12 * k, s12)
    s34 = _select(big, s34 * k, s34)
    s = _select(big, half_range, s)
    f = _select(f > tmax - s, tmax - s, f)
    low = f - s < tmin
    idle = f <= tmin
    k = (f - tmin) / s
    s12 = _select(low, _select(idle, 0.0, s12 * k), s12)
    s34 = _select(low, _select(idle, 0.0, s34 * k), s34)
    f = _select(low, _select(idle, tmin, f), f)
    a12, a34 = ca.fabs(s12), ca.fabs(s34)
    room_up, room_down = tmax - f - a34, f - a12 - tmin
    y_hi = _select(room_down < room_up, room_down, room_up)
    room_up, room_down = tmax - f - a12, f - a34 - tmin
    y_lo = -_select(room_down < room_up, room_down, room_up)
    yz = _clip_elif(yz, y_lo, y_hi)
    return f - s12 - yz, f + s12 - yz, f + s34 + yz, f - s34 + yz


def plant_step_expr(x, u, k):
    """The next plant state (list of :data:`N_X` SX) of :func:`vs_lib.vehicle.plant.step_floats`.

    Parameters
    ----------
    x : casadi.SX (N_X,)
        State (see the module docstring).
    u : casadi.SX (N_U,)
        ``[c_cmd (N); omega_cmd (3, rad/s); wind_W (3, m/s)]``.
    k : casadi.SX (N_CP,)
        The plant's constants (:attr:`vs_lib.vehicle.plant.Quadrotor._constants`).
    """
    (dt, inv_dt, quarter_gain, tmin, tmax, half_range, decay, mean, a, kappa, inv4a, inv4k,
     Jx, Jy, Jz, dt_iJx, dt_iJy, dt_iJz, inv_m, g,
     kpx, kpy, kpz, kix, kiy, kiz, kdx, kdy, kdz, ilim, mrx, mry, mrz,
     neg_kdragx, neg_kdragy, neg_kdragz, has_drag) = (k[i] for i in range(N_CP))
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, T1, T2, T3, T4, ix0, iy0, iz0, wpx, wpy, wpz = (
        x[i] for i in range(N_X))
    c_cmd = u[U_C]
    cx = _clip_elif(u[U_OMEGA], -mrx, mrx)
    cy = _clip_elif(u[U_OMEGA + 1], -mry, mry)
    cz = _clip_elif(u[U_OMEGA + 2], -mrz, mrz)

    # 1. rate PID
    ex, ey, ez = cx - wx, cy - wy, cz - wz
    ix = _clip_elif(ix0 + kix * ex * dt, -ilim, ilim)
    iy = _clip_elif(iy0 + kiy * ey * dt, -ilim, ilim)
    iz = _clip_elif(iz0 + kiz * ez * dt, -ilim, ilim)
    mx = Jx * (kpx * ex + ix - kdx * (wx - wpx) * inv_dt)
    my = Jy * (kpy * ey + iy - kdy * (wy - wpy) * inv_dt)
    mz = Jz * (kpz * ez + iz - kdz * (wz - wpz) * inv_dt)

    # 2.-3. mixer
    d1, d2, d3, d4 = _mix(quarter_gain * c_cmd, mx * inv4a, my * inv4a, mz * inv4k, tmin, tmax, half_range)

    # 4. motor lag
    nT, Fz, Mx, My, Mz = motor_lag_wrench((d1, d2, d3, d4), (T1, T2, T3, T4), mean, decay, a, kappa)

    # 6a. rotational dynamics
    nx, ny, nz = rates_step((wx, wy, wz), (Mx, My, Mz), (Jx, Jy, Jz), (dt_iJx, dt_iJy, dt_iJz))

    # 6b. attitude
    ux = 0.5 * (wx + nx) * dt
    uy = 0.5 * (wy + ny) * dt
    uz = 0.5 * (wz + nz) * dt
    ang2 = ux * ux + uy * uy + uz * uz
    ang = ca.sqrt(ang2)
    cw = _select(ang2 > 1e-16, ca.cos(0.5 * ang), 1.0 - ang2 / 8.0)
    sw = _select(ang2 > 1e-16, ca.sin(0.5 * ang) / ang, 0.5 - ang2 / 48.0)
    rw, rx_, ry_, rz_ = quat_times(qw, qx, qy, qz, cw, sw * ux, sw * uy, sw * uz)
    inv_n = 1.0 / ca.sqrt(rw * rw + rx_ * rx_ + ry_ * ry_ + rz_ * rz_)
    rw, rx_, ry_, rz_ = rw * inv_n, rx_ * inv_n, ry_ * inv_n, rz_ * inv_n

    # 5./6c. translational dynamics
    ax, ay, az = thrust_accel((qw, qx, qy, qz), (rw, rx_, ry_, rz_), Fz * inv_m, g)
    dax, day, daz = drag_accel(rot_from_quat(qw, qx, qy, qz), (vx - u[U_WIND], vy - u[U_WIND + 1], vz - u[U_WIND + 2]),
                               (neg_kdragx, neg_kdragy, neg_kdragz), inv_m)
    ax = _select(has_drag, ax + dax, ax)
    ay = _select(has_drag, ay + day, ay)
    az = _select(has_drag, az + daz, az)
    nvx = vx + ax * dt
    nvy = vy + ay * dt
    nvz = vz + az * dt
    return [px + 0.5 * (vx + nvx) * dt, py + 0.5 * (vy + nvy) * dt, pz + 0.5 * (vz + nvz) * dt,
            nvx, nvy, nvz, rw, rx_, ry_, rz_, nx, ny, nz, *nT, ix, iy, iz, wx, wy, wz]


# --------------------------------------------------------------------------- autopilot
def autopilot_expr(a, k):
    """The outputs (list of :data:`N_AO` SX) of :meth:`vs_lib.vehicle.autopilot.VelocityAutopilot.command`.

    Parameters
    ----------
    a : casadi.SX (N_A,)
        Input (see the module docstring): m/s, rad/s, s, m/s^2, rad.
    k : casadi.SX (N_CA,)
        :attr:`vs_lib.vehicle.autopilot.VelocityAutopilot.compiled_constants`.
    """
    (m, kp_xy, ki_xy, kp_z, ki_z, ilim_xy, ilim_z, acc_xy, acc_up, acc_down, tan_tilt, c_max,
     kp_rp, kp_yaw, integrate_yaw, max_rx, max_ry, max_rz, GRAVITY, _MIN_LIFT) = (k[i] for i in range(N_CA))
    vcx, vcy, vcz, yaw_rate_cmd, vx, vy, vz = (a[i] for i in range(7))
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = (a[7 + i] for i in range(9))
    dt, ix0, iy0, iz0, yaw_sp, has_yaw_sp = (a[16 + i] for i in range(6))

    # 1. velocity PI
    ex, ey, ez = vcx - vx, vcy - vy, vcz - vz
    ix = ix0 + ki_xy * ex * dt
    iy = iy0 + ki_xy * ey * dt
    nrm = _hypot(ix, iy)
    ix, iy = _select(nrm > ilim_xy, ix * (ilim_xy / nrm), ix), _select(nrm > ilim_xy, iy * (ilim_xy / nrm), iy)
    iz = _clip(iz0 + ki_z * ez * dt, -ilim_z, ilim_z)
    ax = kp_xy * ex
    ay = kp_xy * ey
    nrm = _hypot(ax, ay)
    ax, ay = _select(nrm > acc_xy, ax * (acc_xy / nrm), ax), _select(nrm > acc_xy, ay * (acc_xy / nrm), ay)
    ax = ax + ix
    ay = ay + iy
    az = _clip(kp_z * ez, -acc_down, acc_up) + iz

    # 2. thrust vector, tilt limited
    lift = az + GRAVITY
    fx, fy, fz = m * ax, m * ay, m * _select(_MIN_LIFT > lift, _MIN_LIFT, lift)
    fxy = _hypot(fx, fy)
    fxy_max = fz * tan_tilt
    fx, fy = _select(fxy > fxy_max, fx * (fxy_max / fxy), fx), _select(fxy > fxy_max, fy * (fxy_max / fxy), fy)

    # 3. collective
    c = _clip(fx * R02 + fy * R12 + fz * R22, 0.0, c_max)

    # 4. reduced attitude
    fn = ca.sqrt(fx * fx + fy * fy + fz * fz)
    bx = (R00 * fx + R10 * fy + R20 * fz) / fn
    by = (R01 * fx + R11 * fy + R21 * fz) / fn
    bz = (R02 * fx + R12 * fy + R22 * fz) / fn
    sin_t = _hypot(bx, by)
    kt = ca.atan2(sin_t, bz) / sin_t
    wx_c = _select(sin_t > 1e-12, kp_rp * (-by) * kt, 0.0)
    wy_c = _select(sin_t > 1e-12, kp_rp * bx * kt, 0.0)

    # 5. yaw
    yaw = ca.atan2(R10, R00)
    sp = _wrap_pi(_select(has_yaw_sp, yaw_sp, yaw) + yaw_rate_cmd * dt)
    wz_c = _select(integrate_yaw, kp_yaw * _wrap_pi(sp - yaw) + yaw_rate_cmd, yaw_rate_cmd)

    # 6. clip
    return [c, _clip(wx_c, -max_rx, max_rx), _clip(wy_c, -max_ry, max_ry), _clip(wz_c, -max_rz, max_rz),
            ix, iy, iz, _select(integrate_yaw, sp, yaw_sp)]


# --------------------------------------------------------------------------- functions
@contextlib.contextmanager
def literal_sx():
    """Build SX expressions as written: CasADi's on-the-fly simplifications off, restored after.

    Those rewrite e.g. ``(a - (a + b)) + b`` to 0 (the rounding error that
    :func:`_hypot`'s compensated sums keep) and ``x + 0`` to ``x`` (not so for
    ``x = -0.0``), which would change the floats.
    """
    before = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(before)


def substep_expr(x, u, k, a, ka):
    """One physics step with the autopilot's update first when due: ``(x_next, out)`` (lists of SX).

    Parameters
    ----------
    x : casadi.SX (N_X,)
        Plant state.
    u : casadi.SX (N_U,)
        ``[c_cmd (N); omega_cmd (3, rad/s); wind_W (3, m/s)]``; the command is used when not due.
    k : casadi.SX (N_CP,)
        The plant's constants.
    a : casadi.SX (N_AV,)
        ``[due (1.0 or 0.0); v_cmd_W (3, m/s); yaw_rate_cmd (rad/s); dt (s); memory (5)]``, the
        memory of :meth:`vs_lib.vehicle.autopilot.VelocityAutopilot.memory`.
    ka : casadi.SX (N_CA,)
        :attr:`vs_lib.vehicle.autopilot.VelocityAutopilot.compiled_constants`.

    Returns
    -------
    x_next : list of N_X SX
        :func:`plant_step_expr` under the command used.
    out : list of N_AO SX
        ``[c_cmd; omega_cmd (3); integrator (3); yaw_sp]``: the command used, the memory after.
    """
    R0, R1, R2 = rot_from_quat(x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])
    cmd = autopilot_expr([a[1], a[2], a[3], a[4], x[X_V], x[X_V + 1], x[X_V + 2], *R0, *R1, *R2, *(a[5 + i] for i in range(6))],
                         ka)
    due = a[0]
    used = [_select(due, cmd[i], u[i]) for i in range(U_WIND)]          # [c_cmd; omega_cmd]
    memory = [_select(due, cmd[4 + i], a[6 + i]) for i in range(4)]
    return plant_step_expr(x, [*used, *(u[U_WIND + i] for i in range(3))], k), used + memory


def build_substep_function() -> ca.Function:
    """``quad_substep(x, u, k, a, ka) -> (x_next, out)`` on SX (:func:`substep_expr`)."""
    with literal_sx():
        x, u, k = ca.SX.sym("x", N_X), ca.SX.sym("u", N_U), ca.SX.sym("k", N_CP)
        a, ka = ca.SX.sym("a", N_AV), ca.SX.sym("ka", N_CA)
        x_next, out = substep_expr(x, u, k, a, ka)
        return ca.Function("quad_substep", [x, u, k, a, ka], [ca.vertcat(*x_next), ca.vertcat(*out)],
                           ["x", "u", "k", "a", "ka"], ["x_next", "out"])


_FUNCTIONS: dict = {}


def substep_function(compile_: bool | None = None):
    """The compiled substep and how it runs (``"compiled"``, ``"cached"``), or ``(None, "python ...")``.

    ``compile_``: None compiles when a C compiler is on the PATH; False keeps
    the Python code. Never CasADi's virtual machine (slower than the Python
    floats). Built once per process.
    """
    if compile_ is False:
        return None, "python"
    if find_compiler() is None:
        return None, "python (no C compiler)"
    if "quad_substep" not in _FUNCTIONS:
        fun, how = compiled(build_substep_function(), FLAGS)
        _FUNCTIONS["quad_substep"] = (fun, how) if not how.startswith("fallback") else (None, f"python ({how})")
    return _FUNCTIONS["quad_substep"]
