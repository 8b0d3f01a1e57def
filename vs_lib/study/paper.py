"""The paper's comparative study (Sec. V) as one sweep, its tables, and computed verdicts on its claims.

:func:`paper_study` lists the runs; :func:`claims` checks the paper's five
claims (a)-(e) against the records; :func:`reproduce` runs everything and
writes ``results.json``, ``results.csv``, ``results.md`` and the figures
(:mod:`vs_lib.study.figures`). ``python -m vs_lib reproduce`` calls it.

**The paper's experiment** (the default). Simulation scale (Table II(b)
column S, :func:`vs_lib.sim.scenarios.paper_sim`), cases ``"wind-free"`` and
``"wind"``, the methods of the paper's Fig. 6: IBVS, IBVS-MPC, and the two
ESKF methods with the added noise ``sigma^2 = 0.001`` and ``0.01`` placed as
the paper places it, on the state measurement (measured velocity and Euler
angles; none added on ``chi``, :class:`vs_lib.sensing.sensors.MeasurementNoise`), as
the paper only for the ESKF methods unless ``noise_for_all``. The ESKF runs
the headline tuning (``StudyConfig.tuning``, default ``"authors"``: the
numbers of the authors' code, :meth:`vs_lib.estimation.eskf.ESKFParams.authors`, the
public code, the closest record of the filter behind the paper's numbers). Weights (``weights``):

* ``"paper"``: Table III as the paper applied it: aggressive for
  ESKF-PRE-VMPC (both cases) and ESKF-VMPC (wind-free), conservative for
  IBVS-MPC (both) and ESKF-VMPC (wind);
* ``"aggressive"`` / ``"conservative"``: the same setting for every MPC method.

Two *stability probes* in the wind case test claim (d), where the paper
reports its crashes: IBVS-MPC and ESKF-VMPC(0.001) with the aggressive weights.

Small-vehicle scale (column R, :func:`vs_lib.sim.scenarios.paper_real`): SP-NW,
SP-W and BP with ESKF-VMPC and ESKF-PRE-VMPC and the column-R weights, the
degraded analog camera carrying its own ``sigma^2 = 0.001`` on ``chi`` (the
link's detection error) and motion capture an exact state.

**Extended** (``extended=True``, ``reproduce --extended``) adds, beside the
paper's rows: the ESKF methods with ``sigma^2 = 0``, the noise-free floor
against which claim (c)'s noise sensitivity is measured (also alone with
``noise_free_rows``); the robustness rows (the same noise on ``chi`` too,
``"state+chi"``), and the other ESKF tunings (``"as-printed"`` and
``"step-scaled"``) at ``sigma^2 = 0``, 0.001 and 0.01 and on the small
vehicle. ESKF-VMPC is not flown ``"step-scaled"``: its filter steps once per
frame, where that tuning is the as-printed one by construction.

**Completion.** A run completes when it reaches the end of the inspected
interval without a crash, without losing the full view of the pipe for more
than 1 s, and with ``|lateral| <= D/2`` for all but at most 1 s in total
(:mod:`vs_lib.sim.completion`; "off the pipe" otherwise). A verdict is computed
from conditions, each a comparison of our numbers: "reproduced" when all
hold, "not reproduced" when none does, "partially reproduced" otherwise.
"Completes" means every seed completed the inspection; "fails" means at
least half of the seeds failed.
"""

from __future__ import annotations

import dataclasses

from vs_lib.estimation.eskf import TUNING_AUTHORS, TUNING_STEP_SCALED, TUNINGS
from vs_lib.sensing.sensors import NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI
from vs_lib.sim import scenarios
from vs_lib.study.methods import Method
from vs_lib.study.sweeps import RunSpec, spec
from vs_lib.world.pipeline import Pipeline

SIM_CASES = ("wind-free", "wind")


REAL_CASES = scenarios.PAPER_REAL_CASES


WEIGHT_MODES = ("paper", "aggressive", "conservative")


NOISE_LEVELS = (0.001, 0.01)


#: The headline tuning: the numbers of the authors' public code (see the module docstring).
HEADLINE_TUNING = TUNING_AUTHORS


#: Row labels, in the order of the paper's Fig. 6.
IBVS, IBVS_MPC = "IBVS", "IBVS-MPC"


ESKF_VMPC, ESKF_PRE_VMPC = "ESKF-VMPC", "ESKF-PRE-VMPC"


#: Tag of the stability probes (aggressive weights in the wind).
AGGRESSIVE_TAG = "aggressive"


#: Tag of the robustness rows (the added noise on chi too).
CHI_NOISE_TAG = "noise on χ too"


def label(method: str, sigma2: float | None = None, tuning: str | None = None, noise: str = NOISE_ON_STATE,
          probe: bool = False) -> str:
    """Row label: the method, the added noise in parentheses like the paper's Fig. 6, then tags in brackets.

    Tags: the ESKF tuning (every ESKF row carries it), ``"noise on χ too"``
    for the robustness placement, ``"aggressive"`` for a stability probe.
    E.g. ``"ESKF-PRE-VMPC(0.001) [authors]"``, ``"IBVS-MPC [aggressive]"``.
    """
    base = method if sigma2 is None else f"{method}({sigma2:g})"
    tags = [t for t in (tuning, CHI_NOISE_TAG if noise == NOISE_ON_STATE_AND_CHI else None,
                        AGGRESSIVE_TAG if probe else None) if t]
    return base + (f" [{', '.join(tags)}]" if tags else "")


def sim_methods(tuning: str = HEADLINE_TUNING, noise_free: bool = False) -> tuple:
    """Labels of the paper's simulation rows (without the probes) for a headline tuning."""
    levels = ((0.0,) if noise_free else ()) + NOISE_LEVELS
    return (IBVS, IBVS_MPC) + tuple(label(m, s, tuning) for m in (ESKF_VMPC, ESKF_PRE_VMPC) for s in levels)


def probe_methods(tuning: str = HEADLINE_TUNING) -> tuple:
    """Labels of the two stability probes of claim (d)."""
    return (label(IBVS_MPC, probe=True), label(ESKF_VMPC, NOISE_LEVELS[0], tuning, probe=True))


def real_methods(tuning: str = HEADLINE_TUNING) -> tuple:
    """Labels of the small-vehicle rows."""
    return (label(ESKF_VMPC, tuning=tuning), label(ESKF_PRE_VMPC, tuning=tuning))


SIM_METHODS = sim_methods()


PROBE_METHODS = probe_methods()


REAL_METHODS = real_methods()


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What :func:`reproduce` runs.

    Attributes
    ----------
    quick : bool
        One seed and the first ``quick_segments`` segments of the simulation
        track (the small-vehicle tracks are short already and stay whole).
    seeds : int or None
        Seeds per method and case, >= 1 (None: 5, or 1 with ``quick``).
    weights : str
        One of :data:`WEIGHT_MODES` (see the module docstring).
    noise_for_all : bool
        Add the ``sigma^2 = 0.001`` noise to IBVS and IBVS-MPC too.
    quick_segments : int
        Segments of the simulation track in quick mode (1-8).
    tuning : str
        The headline ESKF tuning of the paper's rows, one of :data:`vs_lib.estimation.eskf.TUNINGS`.
    noise_free_rows : bool
        Fly the ESKF methods with ``sigma^2 = 0`` too (claim (c)'s floor; always with ``extended``).
    extended : bool
        Add the robustness rows and the other tunings (see the module docstring).
    """

    quick: bool = False
    seeds: int | None = None
    weights: str = "paper"
    noise_for_all: bool = False
    quick_segments: int = 3
    tuning: str = HEADLINE_TUNING
    noise_free_rows: bool = False
    extended: bool = False

    def __post_init__(self):
        if self.seeds is not None and not (isinstance(self.seeds, int) and self.seeds >= 1):
            raise ValueError(f"StudyConfig.seeds must be None or an integer >= 1, got {self.seeds!r}")
        if self.weights not in WEIGHT_MODES:
            raise ValueError(f"StudyConfig.weights must be one of {WEIGHT_MODES}, got {self.weights!r}")
        if not (isinstance(self.quick_segments, int) and 1 <= self.quick_segments <= 8):
            raise ValueError(f"StudyConfig.quick_segments must be an integer in [1, 8], got {self.quick_segments!r}")
        if self.tuning not in TUNINGS:
            raise ValueError(f"StudyConfig.tuning must be one of {TUNINGS}, got {self.tuning!r}")

    @property
    def flies_floors(self) -> bool:
        """True when the ESKF methods are also flown with ``sigma^2 = 0``."""
        return self.noise_free_rows or self.extended

    @property
    def n_seeds(self) -> int:
        """Seeds per method and case."""
        return self.seeds if self.seeds is not None else (1 if self.quick else 5)

    def describe(self) -> str:
        """One paragraph saying what this configuration runs (stated in the outputs)."""
        track = (f"the first {self.quick_segments} of the 8 segments of the simulation track "
                 f"({8 * self.quick_segments} m, quick mode)" if self.quick else "the whole 64 m simulation track")
        weights = {"paper": "Table III weights applied per method as in the paper",
                   "aggressive": "the aggressive weights (Table III) for every MPC method",
                   "conservative": "the conservative weights (Table III) for every MPC method"}[self.weights]
        noise = ("sigma^2 noise on the state measurement (velocity, Euler angles) as in the paper, "
                 + ("for every method (IBVS and IBVS-MPC with 0.001)" if self.noise_for_all
                    else "for the ESKF methods only, as the paper"))
        extra = ("; extended: noise on chi too, and the other ESKF tunings" if self.extended else "")
        return (f"{self.n_seeds} seed(s) per method and case (seeds 0-{self.n_seeds - 1}); {track}; {weights}; "
                f"{noise}; ESKF tuning '{self.tuning}'"
                + ("; ESKF methods also noise-free" if self.flies_floors else "") + extra
                + "; small-vehicle cases on their whole tracks with the degraded analog camera.")


def _sim_weights(mode: str, method: str, case: str) -> str:
    if mode != "paper":
        return mode
    if method == ESKF_PRE_VMPC:
        return "aggressive"
    if method == ESKF_VMPC:
        return "aggressive" if case == "wind-free" else "conservative"
    return "conservative"                      # IBVS-MPC


def sim_scenario(case: str, config: StudyConfig):
    """The simulation-scale scenario of ``case`` ("wind-free" or "wind"), without added noise."""
    if case not in SIM_CASES:
        raise ValueError(f"case must be one of {SIM_CASES}, got {case!r}")
    pipe = Pipeline.paper_sim_track(config.quick_segments if config.quick else 8)
    return scenarios.paper_sim(wind=case == "wind", pipeline=pipe, name=f"paper-sim {case} ({pipe.name})")


_ESKF_ROWS = ((ESKF_VMPC, "eskf-vmpc"), (ESKF_PRE_VMPC, "eskf-pre-vmpc"))


def _eskf_row(name, ctrl, weights, s2, tuning, noise=NOISE_ON_STATE):
    return Method(label(name, s2, tuning, noise), ctrl, weights, s2, noise, tuning)


def _other_tunings(config: StudyConfig, name: str) -> list[str]:
    """The non-headline tunings flown for ``name`` in the extended study."""
    return [t for t in TUNINGS if t != config.tuning and not (name == ESKF_VMPC and t == TUNING_STEP_SCALED)]


def methods_for(case: str, config: StudyConfig) -> list[Method]:
    """The :class:`~vs_lib.study.methods.Method` rows flown in ``case``."""
    tun = config.tuning
    if case in REAL_CASES:
        out = [Method(label(n, tuning=tun), c, "real", eskf_tuning=tun) for n, c in _ESKF_ROWS]
        if config.extended:
            out += [Method(label(n, tuning=t), c, "real", eskf_tuning=t)
                    for n, c in _ESKF_ROWS for t in _other_tunings(config, n)]
        return out
    base_noise = NOISE_LEVELS[0] if config.noise_for_all else None
    out = [Method(label(IBVS, base_noise), "ibvs", None, base_noise),
           Method(label(IBVS_MPC, base_noise), "ibvs-mpc", _sim_weights(config.weights, IBVS_MPC, case),
                     base_noise)]
    levels = ((0.0,) if config.flies_floors else ()) + NOISE_LEVELS
    for name, ctrl in _ESKF_ROWS:
        w = _sim_weights(config.weights, name, case)
        out += [_eskf_row(name, ctrl, w, s2, tun) for s2 in levels]
    if case == "wind":
        out.append(Method(probe_methods(tun)[0], "ibvs-mpc", "aggressive", base_noise))
        out.append(Method(probe_methods(tun)[1], "eskf-vmpc", "aggressive", NOISE_LEVELS[0],
                             eskf_tuning=tun))
    if config.extended:
        for name, ctrl in _ESKF_ROWS:
            w = _sim_weights(config.weights, name, case)
            out += [_eskf_row(name, ctrl, w, s2, tun, NOISE_ON_STATE_AND_CHI) for s2 in NOISE_LEVELS]
            out += [_eskf_row(name, ctrl, w, s2, t) for t in _other_tunings(config, name)
                    for s2 in (0.0,) + NOISE_LEVELS]
    return out


def is_paper_row(method: Method, config: StudyConfig) -> bool:
    """True for a row of the paper's experiment: the paper's noise placement and the headline tuning."""
    return method.noise == NOISE_ON_STATE and method.eskf_tuning in (None, config.tuning)


def paper_study(config: StudyConfig | None = None) -> list[RunSpec]:
    """Every run of the study, traces kept for seed 0 of the paper's noisy rows (those in the figures)."""
    config = config or StudyConfig()
    specs = []
    for case in SIM_CASES + REAL_CASES:
        sc = sim_scenario(case, config) if case in SIM_CASES else scenarios.paper_real(case)
        for m in methods_for(case, config):
            figure_row = is_paper_row(m, config) and m.sigma2 != 0.0
            for seed in range(config.n_seeds):
                specs.append(spec(case, m, seed, sc, keep_trace=seed == 0 and figure_row))
    return specs
