"""The example registry: every example the package runs, declared once (:data:`EXAMPLES`).

An example is a vehicle, a parameter file and a law mode, plus how each entry point runs it:
``reproduce`` (offline, every example), ``run_examples`` (the ROS nodes over DDS: namespace, sensor
profiles, run length, which report), ``campaign`` and ``tune`` (the batch core, or one run after another
through the single-run path). Every entry point reads these entries; no other module decides by an
example's or a vehicle's name (``test/test_example_registry.py`` scans the sources for such branches).

Adding an example: a parameter file under ``config/`` and one :class:`Example` line below
(``docs/guides/adding-a-vehicle.md``). Standard library and :mod:`.package_data` only: importing this
module imports no ROS, no ``cli`` and no numerics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Tuple

from .package_data import data_dir

#: Sensor profiles (marine_sim.sensors): ``ideal`` is the paper's exact measurement at the controller
#: rate; ``typical`` every sensor at its own rate with its noise and bias; ``harsh`` three times that.
SENSOR_PROFILES = ("ideal", "typical", "harsh")
#: Law modes: Theorem 1 (velocity tracking) and Theorem 2 (position tracking).
MODES = ("velocity", "position")
#: How ``campaign`` runs an example's runs: ``batch``: vectorised in the batch core (scalar vehicles;
#: ``tune`` tunes these); ``single_run``: one run after another through the single-run path inside each
#: Dask task.
CAMPAIGN_PATHS = ("batch", "single_run")
#: What an example's summary reports and plots:
#:
#: * ``estimates``: final estimates and the settling time of every estimate, the RMS tracking error and the
#:   negligible-actuator baseline; figures of the states, the estimates and the baseline
#:   (:func:`.analysis.summarize`, over ROS :func:`..logs.log_report.write_report`);
#: * ``thrusters_and_pose``: every thruster's T̂ against its T over time and the position and attitude
#:   errors of the second half, against the vehicle's targets, beside the known-parameter law and the vehicle's
#:   PID baseline; figures of T̂ / T and of the errors (:func:`.analysis.summarize_thrusters_and_pose`, over ROS
#:   :func:`..logs.log_report.write_pose_report`).
#:
#: :data:`.analysis.SUMMARIES` maps each kind to its summary function.
SUMMARY_KINDS = ("estimates", "thrusters_and_pose")


@dataclass(frozen=True)
class ShippingPlants:
    """The plants and starts ``tune``'s shipping checks run an example's gain sets on
    (:mod:`..campaigns.shipping_checks`; each mirrors a test of the shipped gains, which keeps its own copy of the
    numbers).

    Attributes:
        halved: (true values, initial estimates) of the halved plant (``reproduce --true ... --initial ...``).
        typical: (true values, initial estimates, largest relative deviation, the noisy quantity ``eta`` or ``v``)
            of the run with ``typical`` sensors on another plant and start.
        far_start: the initial estimates above the truth of the far-start check, or None: no such case.
    """

    halved: Tuple[Mapping[str, float], Mapping[str, float]]
    typical: Tuple[Mapping[str, float], Mapping[str, float], float, str]
    far_start: Optional[Mapping[str, float]] = None


@dataclass(frozen=True)
class CommissioningKind:
    """How ``commission`` designs a controller for a vehicle of this example's kind (:mod:`.commissioning`):
    the inertia and damping parameter names, the damping's form (``linear`` or ``quadratic`` in the velocity),
    whether the set-point is an angle, the set-point keys a description needs, and the units of the command and
    the set-point (for the written file's comments).
    """

    inertia: str
    damping: str
    damping_form: str
    angular: bool
    setpoint_keys: Tuple[str, ...]
    units: str


class UnknownExampleError(ValueError):
    """An example name that is not registered; the message lists the registered names."""


@dataclass(frozen=True)
class Example:
    """One example.

    Attributes:
        name: the example's key (``--example``, the ``example`` setting, output folder names).
        title: one line for help texts and figure titles.
        vehicle: the registered vehicle key it runs (:mod:`..vehicles`).
        config: its parameter file, relative to the package's ``config/`` directory.
        mode: the law mode, one of :data:`MODES` (the parameter file's ``mode``).
        namespace: the ROS namespace its nodes run in over DDS (``run_examples``).
        ros_duration_s: simulated duration of its run in the main job [s]; None: the parameter file's
            ``duration_s`` (offline runs always take the file's, unless ``--duration`` is given).
        sensors: sensor profiles ``reproduce`` runs it with.
        ros_sensors: sensor profiles the nodes run it with over ROS (the windowed sensor streams carry
            planar blocks only: a 6-DOF vehicle runs ideal sensors only there).
        campaign: how ``campaign`` runs it (one of :data:`CAMPAIGN_PATHS`), or None: no campaigns.
        campaign_sensors: sensor profiles its campaigns accept.
        summary: what its summary reports and plots, one of :data:`SUMMARY_KINDS`.
        pose_setpoints: its reference publisher sends each set-point as one pose (``reference/pose``,
            every DOF) rather than the scalar ``reference/speed`` / ``reference/heading`` topics.
        offline_only_keys: keys of its parameter file that only the offline run reads; the ROS nodes do
            not take them.
        main_job: one of the main job's default examples (``run_examples`` without ``--examples``).
        shipping_plants: the plants and starts of ``tune``'s shipping checks (:class:`ShippingPlants`; the
            examples ``tune`` tunes), or None.
        commissioning: how ``commission`` designs a controller for a vehicle of its kind
            (:class:`CommissioningKind`), or None: the kind is not commissioned (one example per kind).
    """

    name: str
    title: str
    vehicle: str
    config: str
    mode: str
    namespace: str
    ros_duration_s: Optional[float] = None
    sensors: Tuple[str, ...] = SENSOR_PROFILES
    ros_sensors: Tuple[str, ...] = SENSOR_PROFILES
    campaign: Optional[str] = None
    campaign_sensors: Tuple[str, ...] = SENSOR_PROFILES
    summary: str = "estimates"
    pose_setpoints: bool = False
    offline_only_keys: Tuple[str, ...] = ()
    main_job: bool = False
    shipping_plants: Optional[ShippingPlants] = None
    commissioning: Optional[CommissioningKind] = None

    def __post_init__(self):
        problems = []
        if self.mode not in MODES:
            problems.append(f"mode {self.mode!r} is not one of {MODES}")
        if self.campaign not in CAMPAIGN_PATHS + (None,):
            problems.append(f"campaign {self.campaign!r} is not one of {CAMPAIGN_PATHS} or None")
        if self.summary not in SUMMARY_KINDS:
            problems.append(f"summary {self.summary!r} is not one of {SUMMARY_KINDS}")
        for attr in ("sensors", "ros_sensors", "campaign_sensors"):
            unknown = [p for p in getattr(self, attr) if p not in SENSOR_PROFILES]
            if unknown:
                problems.append(f"{attr}: unknown sensor profiles {unknown}")
        if not self.namespace.startswith("/"):
            problems.append(f"namespace {self.namespace!r} must start with /")
        if self.ros_duration_s is not None and not self.ros_duration_s > 0:
            problems.append(f"ros_duration_s must be > 0 or None, got {self.ros_duration_s!r}")
        if Path(self.config).is_absolute():
            problems.append(f"config {self.config!r} must be relative to the config directory")
        if problems:
            raise ValueError(f"example {self.name}: " + "; ".join(problems))

    def config_path(self) -> Path:
        """The example's parameter file in the package's ``config/`` (:func:`.settings.config_dir`)."""
        return data_dir("config") / self.config


#: The registered examples, by name, in the order help texts list them.
EXAMPLES: Mapping[str, Example] = {e.name: e for e in (
    Example("rov_speed", "Example 1: ROV surge speed, Theorem 1", vehicle="rov_surge",
            config="rov_speed.yaml", mode="velocity", namespace="/rov", campaign="batch", main_job=True,
            shipping_plants=ShippingPlants(
                halved=({"m": 2.0, "d0": 0.5, "T": 0.5}, {"m": 1.0, "d0": 0.25, "T": 0.2}),
                typical=({"m": 3.0, "d0": 1.5, "T": 1.5}, {"m": 6.0, "d0": 0.6, "T": 0.6}, 0.05, "v")),
            commissioning=CommissioningKind("m", "d0", "quadratic", False, (), "thrust [N], speed [m/s]")),
    Example("ship_heading", "Example 2: Nomoto ship heading autopilot, Theorem 2", vehicle="nomoto_ship",
            config="ship_heading.yaml", mode="position", namespace="/ship", campaign="batch", main_job=True,
            shipping_plants=ShippingPlants(
                halved=({"m": 2.0, "d": 0.5, "T": 0.5}, {"m": 1.0, "d": 0.25, "T": 0.2}),
                typical=({"m": 3.0, "d": 1.5, "T": 2.0}, {"m": 10.0, "d": 3.0, "T": 3.0}, 0.05, "eta"),
                far_start={"m": 10.0, "d": 3.0, "T": 3.0}),
            commissioning=CommissioningKind("m", "d", "linear", True, ("step",), "rudder angle [rad], heading [rad]")),
    Example("vessel_velocity", "3-DOF vessel, 4 thrusters, velocity mode (Theorem 1)", vehicle="vessel_3dof",
            config="vessel_velocity.yaml", mode="velocity", namespace="/vessel"),
    Example("vessel_position", "3-DOF vessel, 4 thrusters, position mode (Theorem 2)", vehicle="vessel_3dof",
            config="vessel_position.yaml", mode="position", namespace="/vessel"),
    # 100 Hz lockstep over DDS costs about 15 ms of wall time per step: 150 s in the main job
    # (docs/notes/bluerov2-heavy.md, "Over ROS")
    Example("bluerov2_heavy", "BlueROV2 Heavy, 6 DOF, 8 thrusters, position mode (Theorem 2)",
            vehicle="bluerov2_heavy", config="offline/bluerov2_heavy.yaml", mode="position", namespace="/bluerov2",
            ros_duration_s=150.0, ros_sensors=("ideal",), campaign="single_run", campaign_sensors=("ideal",),
            summary="thrusters_and_pose", pose_setpoints=True,
            offline_only_keys=("initial_pose", "pid"), main_job=True),
)}

#: Names of the registered examples (``reproduce``'s and ``run_examples``' choices, sorted).
NAMES = tuple(sorted(EXAMPLES))
#: The example a command runs without ``--example``.
DEFAULT_EXAMPLE = "rov_speed"


def get(name: str) -> Example:
    """The registered :class:`Example` of a name.

    Raises:
        UnknownExampleError: the name is not registered.
    """
    try:
        return EXAMPLES[name]
    except (KeyError, TypeError):
        raise UnknownExampleError(f"unknown example {name!r}; choose one of {list(NAMES)}") from None


def main_job_examples() -> Tuple[str, ...]:
    """The main job's default examples (``run_examples`` without ``--examples``), in registry order."""
    return tuple(e.name for e in EXAMPLES.values() if e.main_job)


def campaign_examples(path: Optional[str] = None) -> Tuple[str, ...]:
    """Examples ``campaign`` runs (registry order); with ``path``, only those it runs that way
    (``"batch"``: the ones ``tune`` tunes too).
    """
    return tuple(e.name for e in EXAMPLES.values() if e.campaign is not None and path in (None, e.campaign))
