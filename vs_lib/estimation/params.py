"""The tuning of the ESKF (Table II (a) of the paper, and the named presets of :func:`tuning`).

:class:`ESKFParams` holds ``R0``, ``R1`` (Eq. 17), ``S_k``, ``P0``, ``q`` and the
variant of the covariance recursion of Eq. (15); :mod:`vs_lib.estimation.eskf`
builds the filter from them (and re-exports everything here).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vs_lib import validation as check

#: Chi-square quantile (2 dof, 99.9 %) for the innovation gate on chi.
GATE_CHI2_2DOF_999 = 13.815510557964274


@dataclasses.dataclass(frozen=True)
class ESKFParams:
    """Tuning of the ESKF (Table II (a); ``q`` is ours).

    Attributes
    ----------
    R0 : tuple (5,)
        Diagonal of ``R_k`` for a fresh image (chi in rad^2 / normalized^2, v in (m/s)^2).
    R1 : tuple (5,)
        Diagonal of ``R_k`` for a predicted feature (Eq. 17), ``R1 >= R0``.
    S_k : tuple (5,)
        Diagonal of the process-noise bound ``S_k``.
    P0 : tuple (10,)
        Diagonal of the initial covariance (> 0).
    q : tuple (5,)
        Bounds on ``E(D_i^2)``, the squared change of each disturbance per
        step. The paper gives none. We take ``(dd/dt)^2 ts^2`` for rates of
        change of the disturbance of about 0.1 (rad/s)/s on the feature
        channels and 1 (m/s^2)/s on the velocity channels, at ts = 0.01 s.
    variant : str
        ``"paper"`` (Eq. 15 as printed) or ``"bai"`` (factor ``1 + 1/alpha``).
    gate_chi2 : float
        Innovation gate on the chi part of a fresh frame (NIS, 2 dof); a frame
        above it is treated as no frame. ``inf`` disables the gate.
    gate_max_rejects : int
        After this many consecutive rejected frames the next one is accepted,
        so that a real jump (or a diverged estimate) cannot lock the filter out.
    """

    R0: tuple = (0.01, 0.01, 0.01, 0.01, 0.01)
    R1: tuple = (0.1, 0.1, 0.01, 0.01, 0.01)
    S_k: tuple = (0.001, 0.001, 0.001, 0.001, 0.001)
    P0: tuple = (0.5,) * 5 + (1.0,) * 5
    q: tuple = (1e-6, 1e-6, 1e-4, 1e-4, 1e-4)
    variant: str = "paper"
    gate_chi2: float = GATE_CHI2_2DOF_999
    gate_max_rejects: int = 5

    @classmethod
    def as_printed(cls) -> "ESKFParams":
        """Eq. (15) exactly as printed, with Table II(a)'s ``R0``, ``R1``, ``S_k``, ``P0`` and *our* ``q``.

        Table II gives ``R0 = 0.01 I``, ``R1 = diag(0.1, 0.1, 0.01, 0.01, 0.01)``,
        ``S_k = 0.001 I`` and ``P0`` (0.5 on the states, 1 on the disturbances)
        but no ``q``: ours is ``(1e-6, 1e-6, 1e-4, 1e-4, 1e-4)`` (see the class
        docstring), which gives ``alpha = sqrt(tr Q1 / tr P0) ~ 0.028``. The
        covariance recursion has no ``(1 + 1/alpha)`` factor on ``Q1``
        (``variant="paper"``). These are the defaults of ``ESKFParams()``.
        """
        return cls()

    @classmethod
    def authors(cls) -> "ESKFParams":
        """The numbers of the authors' public code (their disturbance-observer header).

        ``q = 1e-8`` on every disturbance channel, so ``Q_k = 5 diag(q)``,
        ``Q1 = 4 Q_k`` and ``alpha = sqrt(tr Q1 / tr P0) ~ 3.65e-4``, computed
        once from ``P0`` (0.5 on the states, 1 on the disturbances) as they do;
        the factor ``(1 + 1/alpha)`` on ``Q1`` of Bai's bound (``variant="bai"``);
        ``R0 = 0.01 I``, ``R1 = 0.1 I`` on all five channels (the paper's Table
        II prints 0.01 on the velocity channels of ``R1``), ``S_k = 0.001 I``.
        No noise term is scaled by the step length, as there.
        """
        return cls(R0=(0.01,) * 5, R1=(0.1,) * 5, S_k=(0.001,) * 5, P0=(0.5,) * 5 + (1.0,) * 5,
                   q=(1e-8,) * 5, variant="bai")

    @classmethod
    def step_scaled(cls, step_s: float, frame_period_s: float, base: "ESKFParams | None" = None) -> "ESKFParams":
        """``base`` (default :meth:`as_printed`) with its noise stated per unit time instead of per step (ours).

        Eq. (15) adds ``S_k`` and ``Q1`` (through ``q``) once per filter step, so
        a filter stepping at 100 Hz assumes 1 / (0.01 s x 15 Hz) = 6.7 times
        more process noise per second than one stepping at the 15 Hz frames. Here
        the frame period is the reference: with ``f = step_s / frame_period_s``,
        ``S_k`` and ``q`` are multiplied by ``f`` (a random walk's variance grows
        with time) and ``R1`` on ``chi`` is divided by ``f``: the ``1/f``
        pseudo-measurements of one frame interval all carry that frame's error,
        so together they get the weight of about one measurement. ``alpha`` then
        follows from the scaled ``Q1`` by its formula. For a filter that steps
        once per frame (``f = 1``) this is ``base`` itself.

        Parameters
        ----------
        step_s : float
            The filter's step, s (> 0, at most ``frame_period_s``).
        frame_period_s : float
            The camera's frame period, s (> 0).
        base : ESKFParams, optional
        """
        for name, v in (("step_s", step_s), ("frame_period_s", frame_period_s)):
            check.positive("ESKFParams.step_scaled", name, v, unit="s", types=(int, float))
        if step_s > frame_period_s * (1 + 1e-9):
            raise ValueError(f"ESKFParams.step_scaled: step_s must be <= frame_period_s "
                             f"({frame_period_s:g} s), got {step_s:g} s")
        base = base if base is not None else cls.as_printed()
        f = min(1.0, step_s / frame_period_s)
        R1 = (base.R1[0] / f, base.R1[1] / f) + tuple(base.R1[2:])
        return dataclasses.replace(base, S_k=tuple(f * x for x in base.S_k), q=tuple(f * x for x in base.q),
                                   R1=R1)

    def __post_init__(self):
        for name, n in (("R0", 5), ("R1", 5), ("S_k", 5), ("P0", 10), ("q", 5)):
            check.diagonal("ESKFParams", name, getattr(self, name), n)
        if np.any(np.asarray(self.P0) <= 0):
            raise ValueError(f"ESKFParams.P0 must be positive definite (all diagonal entries > 0), got {self.P0}")
        if np.any(np.asarray(self.R0) <= 0):
            raise ValueError(f"ESKFParams.R0 must be positive definite (entries > 0), got {self.R0}")
        if np.any(np.asarray(self.R1) < np.asarray(self.R0)):
            raise ValueError(f"ESKFParams.R1 must be >= R0 entry by entry (Eq. 17), got R1={self.R1}, R0={self.R0}")
        if self.variant not in ("paper", "bai"):
            raise ValueError(f"ESKFParams.variant must be 'paper' or 'bai', got {self.variant!r}")
        if not self.gate_chi2 > 0:
            raise ValueError(f"ESKFParams.gate_chi2 must be > 0, got {self.gate_chi2}")
        if int(self.gate_max_rejects) != self.gate_max_rejects or self.gate_max_rejects < 0:
            raise ValueError(f"ESKFParams.gate_max_rejects must be a whole number >= 0, got {self.gate_max_rejects}")


#: Named filter tunings (:func:`tuning`): Eq. (15) as printed with our q, the authors' code, per unit time.
TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED = "as-printed", "authors", "step-scaled"
TUNINGS = (TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED)


def tuning(name: str, step_s: float, frame_period_s: float) -> ESKFParams:
    """The :class:`ESKFParams` preset called ``name`` for a filter stepping every ``step_s`` s.

    Parameters
    ----------
    name : str
        One of :data:`TUNINGS`: ``"as-printed"`` (:meth:`ESKFParams.as_printed`),
        ``"authors"`` (:meth:`ESKFParams.authors`) or ``"step-scaled"``
        (:meth:`ESKFParams.step_scaled` of the as-printed numbers).
    step_s : float
        The filter's nominal step, s: the state period for ESKF-PRE, the frame
        period for the frames-only ESKF (only ``"step-scaled"`` uses it).
    frame_period_s : float
        The camera's frame period, s.
    """
    if name == TUNING_AS_PRINTED:
        return ESKFParams.as_printed()
    if name == TUNING_AUTHORS:
        return ESKFParams.authors()
    if name == TUNING_STEP_SCALED:
        return ESKFParams.step_scaled(step_s, frame_period_s)
    raise ValueError(f"ESKF tuning must be one of {TUNINGS}, got {name!r}")
