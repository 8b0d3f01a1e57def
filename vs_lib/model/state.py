"""Index names of the unified model's vectors, defined once.

Every other module addresses the state, input and disturbance vectors
through these names instead of bare integers.

State ``x`` (8,), Eq. (10) of the paper::

    x = [theta, r, vx, vy, vz, phi, beta, alpha]
         chi (rad, -)   v_W (m/s)   psi = roll, pitch, yaw (rad)

Input ``u`` (4,)::

    u = [wx, wy, wz, c]   body rates (rad/s), collective thrust (N)

Disturbance ``d`` (5,) acts on the first five state channels (``E = [I5; 0]``).
"""

from __future__ import annotations

# --- state x (8,) -----------------------------------------------------------
THETA, R, VX, VY, VZ, PHI, BETA, ALPHA = range(8)
NX = 8
CHI = slice(THETA, R + 1)          # image feature (theta, r)
V = slice(VX, VZ + 1)              # world-frame velocity of B, m/s
PSI = slice(PHI, ALPHA + 1)        # Euler angles (roll, pitch, yaw), rad
STATE_NAMES = ("theta", "r", "vx", "vy", "vz", "phi", "beta", "alpha")

# --- input u (4,) -----------------------------------------------------------
WX, WY, WZ, C = range(4)
NU = 4
OMEGA = slice(WX, WZ + 1)          # body rates, rad/s
INPUT_NAMES = ("wx", "wy", "wz", "c")

# --- lumped disturbance d (5,) on the first five channels -------------------
ND = 5
DIST_NAMES = ("d_theta", "d_r", "d_vx", "d_vy", "d_vz")

# --- twist nu = [v_W; omega_B] (6,) ------------------------------------------
NNU = 6
NU_V = slice(0, 3)
NU_OMEGA = slice(3, 6)

# --- feature points eta = (x1, y1, x2, y2), normalized ----------------------
NETA = 4
