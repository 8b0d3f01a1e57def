"""Reference solutions of notebook 08 (the terrain-adaptive climb rate, Eq. 24, and its gains)."""


def v_zd(rho, rho_f, rho_d, v_hd, k1, k2, c_v):
    return k1 * (1.0 / rho_d - 1.0 / rho) + k2 * (rho_f - rho) / c_v * v_hd


SOLUTIONS = {"terrain-law": v_zd, "terrain-gains": (400.0, 1.5)}
