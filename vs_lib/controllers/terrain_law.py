"""Terrain-adaptive vertical velocity reference, Eq. (24).

``v_zd = k1 (1/rho_d - 1/rho) + k2 (rho_f - rho) / c_v * v_hd``

* The first term regulates the apparent width: the width is inversely
  proportional to the distance, so ``1/rho`` measures the height. Too high
  (``rho < rho_d``) gives ``v_zd < 0``: descend.
* The second term anticipates slopes from the image alone: on an uphill
  stretch ahead the pipe is nearer at the front row, so it looks wider there
  (``rho_f > rho``) and the vehicle climbs in proportion to its speed.
"""

from __future__ import annotations

import dataclasses

from vs_lib import validation as check


@dataclasses.dataclass(frozen=True)
class TerrainLawParams:
    """Gains of Eq. (24).

    Attributes
    ----------
    k1 : float
        Width-regulation gain, px m/s (>= 0). The authors used 400.
    k2 : float
        Slope-anticipation gain, dimensionless (>= 0). The authors used 1.5.
    c_v : float
        Normalizing image distance, px (> 0); the authors used half the image height.
    max_vz : float
        Bound on |v_zd|, m/s (> 0).
    """

    k1: float = 400.0
    k2: float = 1.5
    c_v: float = 240.0
    max_vz: float = 1.0

    def __post_init__(self):
        for name, unit in (("k1", "px m/s"), ("k2", "(-)")):
            check.nonnegative("TerrainLawParams", name, getattr(self, name), unit=unit)
        for name, unit in (("c_v", "px"), ("max_vz", "m/s")):
            check.positive("TerrainLawParams", name, getattr(self, name), unit=unit)

    @classmethod
    def for_camera(cls, camera, **kw) -> "TerrainLawParams":
        """The authors' choice ``c_v = image height / 2``."""
        return cls(c_v=0.5 * camera.height, **kw)


def vertical_velocity_reference(rho: float, rho_f: float, rho_d: float, v_hd: float,
                                params: TerrainLawParams) -> float:
    """``v_zd`` of Eq. (24), m/s, clipped to ``+-max_vz``.

    Parameters
    ----------
    rho, rho_f : float
        Widths on the centre and front rows, px (> 0).
    rho_d : float
        Desired width, px (> 0).
    v_hd : float
        Desired horizontal speed, m/s.
    """
    if not (rho > 0 and rho_f > 0 and rho_d > 0):
        raise ValueError(f"widths must be > 0 px, got rho={rho}, rho_f={rho_f}, rho_d={rho_d}")
    vz = params.k1 * (1.0 / rho_d - 1.0 / rho) + params.k2 * (rho_f - rho) / params.c_v * v_hd
    return max(-params.max_vz, min(params.max_vz, vz))
