"""Missions as frozen data: vehicle, camera, pipeline, wind, sensors, rates and limits.

``paper_sim(...)`` is the paper's simulation set-up (Table II, column S) on the
default eight-segment track. A scenario holds only parameters (the wind as a
parameter object with ``build()``), so one scenario can be flown many times
with different seeds and controllers.
"""

from __future__ import annotations

import dataclasses
import math

from vs_lib import validation as check
from vs_lib import world
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sensing.sensors import (
    NOISE_ON_STATE,
    CameraSensorParams,
    MeasurementNoise,
    StateSensorParams,
)
from vs_lib.vehicle.autopilot import VelocityAutopilotParams
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.world.pipeline import Pipeline


def height_for_width(camera: Camera, D: float, rho_d: float) -> float:
    """Body height above the pipe axis (m) at which the pipe looks ``rho_d`` px wide on the centre row.

    From straight above, the two occluding rays of a cylinder of radius
    ``R = D/2`` at distance ``d`` from the camera make the half-angle
    ``asin(R/d)``, so ``rho = 2 fu tan(asin(R/d))`` and
    ``d = R / sin(atan(rho / (2 fu)))``. The camera hangs ``-t_BC[2]`` below
    the body origin. (Eq. 6 reads the same width as the depth
    ``fu D / rho = sqrt(d^2 - R^2)``.)
    """
    if not (rho_d > 0 and D > 0):
        raise ValueError(f"rho_d (> 0 px) and D (> 0 m) required, got rho_d={rho_d}, D={D}")
    d = 0.5 * D / math.sin(math.atan(rho_d / (2.0 * camera.fu)))
    return d - float(camera.t_BC[2])


#: How detections are made: the exact silhouette, or rendered images and the detector.
VISION_MODES = ("silhouette", "image")


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """One inspection mission.

    Attributes
    ----------
    name : str
        Label used in logs and tables.
    vehicle : QuadrotorParams
        The plant (its ``thrust_map_gain`` is unknown to the controllers).
    camera : Camera
    rows : FeatureRows
        Image rows of ``eta1``/``rho`` and ``eta2``/``rho_f``, px.
    pipeline : Pipeline
    wind : object
        Wind parameters with ``build()`` returning a model with ``reset(rng)``
        and ``velocity(t, p)`` (:mod:`vs_lib.world.wind`).
    state_sensor : StateSensorParams
        Its ``rate_hz`` is also the controller's tick rate.
    camera_sensor : CameraSensorParams
        The camera's own behaviour (rate, latency, detection noise, losses).
    added_noise : MeasurementNoise
        The study's added noise ``N(0, sigma^2 I)`` and its placement, on top
        of both sensors' own settings (:meth:`sensor_params` combines them).
    autopilot : VelocityAutopilotParams
        The PX4-like velocity loop used by velocity-command controllers.
    physics_hz : float
        Plant integration rate, Hz (>= 500 and an integer multiple of the state rate).
    v_hd : float
        Desired horizontal inspection speed, m/s (> 0).
    rho_d : float
        Desired apparent pipe width, px (> 0).
    start_s : float
        Arc length of the start point along the pipe, m.
    start_height : float
        Body height above the pipe axis at the start, m (> D/2).
    start_lateral : float
        Sideways start offset from the axis, m (+ to the left of the pipe's direction).
    start_yaw_offset : float
        Start heading minus the pipe's heading, rad.
    end_margin : float
        The inspection is complete ``end_margin`` m before the pipe's end, m (>= 0).
    t_max : float
        Time limit, s (> 0).
    lost_timeout_s : float
        Longest time without a full view of the pipe before the mission fails, s (> 0).
    max_lateral_m : float
        Horizontal distance from the axis beyond which the vehicle has left the pipe, m (> 0):
        the run stops at once ("left the pipe").
    max_off_pipe_s : float
        Longest total time the vehicle may fly with ``|lateral| > D/2`` (no
        longer above the pipe, so not inspecting it) before the run fails "off
        the pipe", s (> 0; :mod:`vs_lib.sim.completion`).
    metrics_start_s : float
        RMSEs are computed from this time on, s (>= 0).
    vision_mode : str
        ``"silhouette"``: detections are the exact silhouette on the feature
        rows; ``"image"``: rendered camera images read by the detector
        (:mod:`vs_lib.sensing.renderer`, :mod:`vs_lib.sensing.detector`).
    render : vs_lib.sensing.renderer.RenderParams or None
        Image appearance and degradations in image mode (None: ``RenderParams.clean()``).
    detector : vs_lib.sensing.detector.DetectorParams or None
        Detector settings in image mode (None: the defaults).
    """

    name: str
    vehicle: QuadrotorParams
    camera: Camera
    rows: FeatureRows
    pipeline: Pipeline
    wind: object
    state_sensor: StateSensorParams
    camera_sensor: CameraSensorParams
    autopilot: VelocityAutopilotParams
    added_noise: MeasurementNoise = MeasurementNoise()
    physics_hz: float = 500.0
    v_hd: float = 0.5
    rho_d: float = 300.0
    start_s: float = 1.0
    start_height: float = 2.4
    start_lateral: float = 0.0
    start_yaw_offset: float = 0.0
    end_margin: float = 1.0
    t_max: float = 200.0
    lost_timeout_s: float = 1.0
    max_lateral_m: float = 3.0
    max_off_pipe_s: float = 1.0
    metrics_start_s: float = 0.0
    vision_mode: str = "silhouette"
    render: object = None
    detector: object = None

    def __post_init__(self):
        for name, unit in (("physics_hz", "Hz"), ("v_hd", "m/s"), ("rho_d", "px"), ("t_max", "s"),
                           ("lost_timeout_s", "s"), ("max_lateral_m", "m"), ("max_off_pipe_s", "s")):
            check.positive("Scenario", name, getattr(self, name), unit=unit, types=(int, float))
        state_hz = self.state_sensor.rate_hz
        cam_hz = self.camera_sensor.rate_hz
        if self.physics_hz < 500:
            raise ValueError(f"Scenario.physics_hz must be >= 500 Hz, got {self.physics_hz}")
        if not self.physics_hz >= state_hz:
            raise ValueError(f"Scenario.physics_hz ({self.physics_hz} Hz) must be >= the state and controller "
                             f"rate state_sensor.rate_hz ({state_hz} Hz)")
        ratio = self.physics_hz / state_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"Scenario.physics_hz ({self.physics_hz} Hz) must be an integer multiple of "
                             f"state_sensor.rate_hz ({state_hz} Hz)")
        if not cam_hz <= state_hz:
            raise ValueError(f"camera_sensor.rate_hz ({cam_hz} Hz) must be <= the state and controller rate "
                             f"state_sensor.rate_hz ({state_hz} Hz)")
        if not (0.0 <= self.start_s < self.pipeline.length - self.end_margin):
            raise ValueError(f"Scenario.start_s must lie in [0, pipeline.length - end_margin = "
                             f"{self.pipeline.length - self.end_margin:.2f}) m, got {self.start_s}")
        if not self.start_height > 0.5 * self.pipeline.D:
            raise ValueError(f"Scenario.start_height must be above the pipe top (> D/2 = {0.5 * self.pipeline.D} m), "
                             f"got {self.start_height}")
        if not self.end_margin >= 0:
            raise ValueError(f"Scenario.end_margin must be >= 0 m, got {self.end_margin}")
        if not self.metrics_start_s >= 0:
            raise ValueError(f"Scenario.metrics_start_s must be >= 0 s, got {self.metrics_start_s}")
        if self.vision_mode not in VISION_MODES:
            raise ValueError(f"Scenario.vision_mode must be one of {VISION_MODES}, got {self.vision_mode!r}")
        if self.render is not None and type(self.render).__name__ != "RenderParams":
            raise ValueError(f"Scenario.render must be None or a vs_lib.sensing.renderer.RenderParams, got "
                             f"{type(self.render).__name__}")
        if self.detector is not None and type(self.detector).__name__ != "DetectorParams":
            raise ValueError(f"Scenario.detector must be None or a vs_lib.sensing.detector.DetectorParams, got "
                             f"{type(self.detector).__name__}")
        if not isinstance(self.added_noise, MeasurementNoise):
            raise ValueError(f"Scenario.added_noise must be a vs_lib.sensing.sensors.MeasurementNoise, got "
                             f"{type(self.added_noise).__name__}")
        if not callable(getattr(self.wind, "build", None)):
            raise ValueError(f"Scenario.wind must be wind parameters with build() (vs_lib.world.wind), got "
                             f"{type(self.wind).__name__}")

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def sensor_params(self) -> tuple[StateSensorParams, CameraSensorParams]:
        """The sensors as flown: ``state_sensor`` and ``camera_sensor`` with :attr:`added_noise` applied."""
        return self.added_noise.apply(self.state_sensor, self.camera_sensor)

    @property
    def inspection_length(self) -> float:
        """Arc length to fly, m."""
        return self.pipeline.length - self.end_margin - self.start_s


#: The paper's unknown thrust mapping: the plant makes this share of the commanded
#: thrust. The paper gives no number; 0.95 is a 5 % map error, large enough that a
#: controller without disturbance estimation sinks or climbs visibly.
PAPER_THRUST_MAP_GAIN = 0.95


def paper_sim(wind: bool = False, sigma2: float | None = None, camera_rate_hz: float = 15.0,
              pipeline: Pipeline | None = None, noise_placement: str = NOISE_ON_STATE, **changes) -> Scenario:
    """The paper's simulation set-up (Sec. V-B, Table II column S).

    1.5 kg Iris-like vehicle with a 5 % thrust-map error, the 848x480 camera,
    D = 1.5 m, v_hd = 0.5 m/s, rho_d = 300 px, the eight-segment track, state
    measurements at 100 Hz and image features at ``camera_rate_hz``.

    Parameters
    ----------
    wind : bool
        The paper's wind case: mean 3 m/s along +y_W, variance 0.04 (m/s)^2.
    sigma2 : float or None
        The paper's added measurement noise ``N(0, sigma^2 I)`` (0.001, 0.01),
        placed as ``noise_placement`` says (:class:`vs_lib.sensing.sensors.MeasurementNoise`).
        None: exact measurements.
    camera_rate_hz : float
        Frame rate, Hz.
    pipeline : Pipeline, optional
        Another track (default ``Pipeline.paper_sim_track()``).
    noise_placement : str
        ``"state"`` (default): the paper's placement, on the measured velocity
        and Euler angles, none added on ``chi``; ``"state+chi"``: on ``chi``
        too (a robustness case, :data:`vs_lib.sensing.sensors.NOISE_PLACEMENTS`).
    **changes
        Any other :class:`Scenario` field.
    """
    cam = Camera.paper_sim()
    pipe = pipeline or Pipeline.paper_sim_track()
    rho_d = 300.0
    if sigma2 is not None and not (isinstance(sigma2, (int, float)) and math.isfinite(sigma2) and sigma2 >= 0):
        raise ValueError(f"sigma2 must be None or a variance >= 0, got {sigma2!r}")
    noise = MeasurementNoise(0.0 if sigma2 is None else float(sigma2), noise_placement)
    fields = dict(
        name="paper-sim" + ("-wind" if wind else "") + (f"-s2={sigma2:g}" if sigma2 else "")
             + ("-chi" if noise.on_chi else ""),
        vehicle=dataclasses.replace(QuadrotorParams.iris(), thrust_map_gain=PAPER_THRUST_MAP_GAIN),
        camera=cam,
        rows=FeatureRows.for_camera(cam),
        pipeline=pipe,
        wind=world.GaussianGust.paper().params if wind else world.NoWindParams(),
        state_sensor=StateSensorParams(rate_hz=100.0),
        camera_sensor=CameraSensorParams(rate_hz=camera_rate_hz),
        added_noise=noise,
        autopilot=VelocityAutopilotParams(),
        physics_hz=500.0,
        v_hd=0.5,
        rho_d=rho_d,
        start_s=1.0,
        start_height=height_for_width(cam, pipe.D, rho_d),
        end_margin=1.0,
        t_max=1.6 * (pipe.length - 2.0) / 0.5 + 20.0,
    )
    fields.update(changes)
    return Scenario(**fields)


#: The small-vehicle cases of the paper's real-world experiments (Sec. V-C, Table IV).
PAPER_REAL_CASES = ("SP-NW", "SP-W", "BP")


def degraded_analog_camera(**changes) -> CameraSensorParams:
    """The small vehicle's analog camera link as a sensor model (our numbers; the paper gives none).

    The paper describes the 5.8 GHz analog link only qualitatively: poor
    reception, severe noise, lost edges and false detections (its Fig. 10).
    We model that as, per frame: a 10 Hz effective detection rate (lower than
    the simulation camera's 15 Hz), 40 ms capture-to-detection latency,
    ``sigma^2 = 0.001`` feature noise and 3 px width noise, 10 % independent
    dropouts plus bursts of lost frames (entered with 3 % per frame, 4 frames
    long on average: the rolling bars of a weak link), and 5 % outliers (a
    false edge moved by 40-120 px, i.e. 0.5-1.5 x 80 px). Over a 10 s run
    that is about 14 lost frames and 4 wrong ones in 100.
    """
    fields = dict(rate_hz=10.0, latency_s=0.04, sigma2_chi=0.001, sigma_rho_px=3.0, p_dropout=0.10,
                  p_burst=0.03, burst_mean_frames=4.0, p_outlier=0.05, outlier_shift_px=80.0)
    fields.update(changes)
    return CameraSensorParams(**fields)


def paper_real(case: str = "SP-NW", **changes) -> Scenario:
    """The paper's small-vehicle experiments (Sec. V-C, Table II column R) as simulated missions.

    The 44 g modified Crazyflie (:meth:`QuadrotorParams.crazyflie_modified`,
    with the same 5 % thrust-map error as :func:`paper_sim`), the 756x560
    analog camera (:meth:`Camera.crazyflie`) behind
    :func:`degraded_analog_camera`, the 0.2 m pipe, ``v_hd = 0.3`` m/s and
    ``rho_d = 300`` px. State measurements at 100 Hz (motion capture).

    Parameters
    ----------
    case : {"SP-NW", "SP-W", "BP"}
        ``"SP-NW"``: the straight pipe (:meth:`Pipeline.cf_straight`), no wind;
        ``"SP-W"``: the same pipe with the fan of :meth:`vs_lib.world.wind.FanJet.paper_real`
        plus a 0.3 m/s room draft along +y_W (the paper: the airflow reaches the
        whole area); ``"BP"``: the pipe with the near-100 deg bend
        (:meth:`Pipeline.cf_bend`), no wind.
    **changes
        Any other :class:`Scenario` field.
    """
    if case not in PAPER_REAL_CASES:
        raise ValueError(f"case must be one of {PAPER_REAL_CASES}, got {case!r}")
    cam = Camera.crazyflie()
    pipe = Pipeline.cf_bend() if case == "BP" else Pipeline.cf_straight()
    if case == "SP-W":
        fan = world.FanJet.paper_real().params
        wind = dataclasses.replace(fan, background=(0.0, 0.3, 0.0))
    else:
        wind = world.NoWindParams()
    rho_d, v_hd = 300.0, 0.3
    s0, s1 = pipe.inspected
    fields = dict(
        name=f"paper-real-{case}",
        vehicle=dataclasses.replace(QuadrotorParams.crazyflie_modified(), thrust_map_gain=PAPER_THRUST_MAP_GAIN),
        camera=cam,
        rows=FeatureRows.for_camera(cam),
        pipeline=pipe,
        wind=wind,
        state_sensor=StateSensorParams(rate_hz=100.0),
        camera_sensor=degraded_analog_camera(),
        autopilot=VelocityAutopilotParams(),
        physics_hz=500.0,
        v_hd=v_hd,
        rho_d=rho_d,
        start_s=s0,
        start_height=height_for_width(cam, pipe.D, rho_d),
        end_margin=pipe.length - s1,
        t_max=2.0 * (s1 - s0) / v_hd + 5.0,
        lost_timeout_s=1.0,
        max_lateral_m=0.5,
    )
    fields.update(changes)
    return Scenario(**fields)
