"""Every registered vehicle through every entry point; nothing else is offered.

For each key of :data:`marine_adaptive_control.vehicles.REGISTRY` (the ``vehicle`` setting's choices):
``reproduce`` offline, then a short run over real DDS of ``simulator``, ``controller``,
``reference_publisher`` and ``recorder`` (lockstep in simulated time, as the main job runs them),
then the log report of the recorded MCAP (``replay --report``). Each must exit 0 with no traceback
and produce the vehicle's estimates by name. A vehicle outside the registry is refused with a clear
message by the settings, the nodes and ``reproduce``.

The executables are found as ``ros2 run`` finds them (``install/setup.bash`` sourced, as
``bash scripts/dev.sh test`` does); each vehicle gets its own ROS_DOMAIN_ID.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from ros_processes import new_domain_id

from marine_adaptive_control.runs.settings import RunSettings, SettingsError, from_mapping
from marine_adaptive_control.runs.vehicle_settings import BROADCAST, default_settings, names_for, resolve
from marine_adaptive_control.vehicles import (
    FORM_KEYS,
    NAMES,
    REGISTRY,
    DefaultLimits,
    UnknownVehicleError,
    Vehicle,
    VehicleFrames,
    get,
)

pytestmark = pytest.mark.offline

PKG = "marine_adaptive_control"
UNDER_DEV_SH = os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1"
RUN_TIMEOUT_S = 120.0
DURATION_S = 2.0


def executable(name):
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix(PKG)) / "lib" / PKG / name
        if exe.is_file():
            return [str(exe)]
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    if UNDER_DEV_SH:
        pytest.fail(f"{name} is not installed in the colcon install space")
    pytest.skip(f"{name} not installed; run `bash scripts/dev.sh test`")


def config_for(name, path):
    """A ROS 2 parameter file for a short run of vehicle ``name`` with finite limits and bounds."""
    veh = get(name)
    params = {
        "example": f"registry_{name}", "vehicle": name, "mode": "velocity", "duration_s": DURATION_S,
        "true_values": dict(veh.true_values),
        "limits": {"u_min": [-100.0], "u_max": [100.0], "rate_max": [1000.0]},
        # θ_min 1e-3, or 0 for a vehicle with a zero parameter (the BlueROV2's sway, roll and yaw linear damping)
        "adaptation": {"theta_min": [min(1e-3, min(veh.true_values[k] for k in veh.parameter_names))],
                       "theta_max": [1e4], "T_min": [0.01], "T_max": [100.0]},
        "reference": {"lower": [-10.0], "upper": [10.0], "schedule_times": [0.0, 1.0],
                      "schedule_values": [0.2] * veh.n + [0.4] * veh.n},
    }
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


def run(cmd, timeout=RUN_TIMEOUT_S, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL, **kw)


def test_settings_offer_exactly_the_registered_vehicles():
    field = next(f for f in RunSettings.__dataclass_fields__.values() if f.name == "vehicle")
    # the registered vehicles, then the scalar kinds' other damping forms (vehicles/damping_forms.py)
    assert tuple(field.metadata["choices"]) == NAMES + FORM_KEYS and NAMES == tuple(sorted(REGISTRY))
    assert all(key.split(":")[0] in ("rov_surge", "nomoto_ship") for key in FORM_KEYS)
    with pytest.raises(SettingsError, match="vehicle: 'rov_6dof' is not one of"):
        from_mapping({"vehicle": "rov_6dof"})
    with pytest.raises(UnknownVehicleError, match="choose one of"):
        get("submarine")


@pytest.mark.parametrize("name", NAMES)
def test_registry_entry_is_complete_and_consistent(name):
    veh = get(name)
    spec = veh.spec()
    assert (spec.dof_names, spec.actuator_names, spec.parameter_names, spec.time_constant_names) == \
        (veh.dof_names, veh.actuator_names, veh.parameter_names, veh.time_constant_names)
    r = resolve(default_settings(name))
    assert r.vehicle is veh and r.sample_time == 0.1
    assert r.per["gains.k_u"] == (2.0,) * veh.p and r.per["gains.gamma"] == (10.0,) * veh.q
    plant = veh.plant(dict(r.true_values), substeps=2, limits=r.limits)
    x = plant.propagate(plant.initial_state(), np.ones(veh.p), 0.1)
    assert np.all(np.isfinite(x)) and x.shape == (2 * veh.n + veh.p,)
    frames = VehicleFrames(name)
    eta, v, a = np.linspace(0.1, 0.3, veh.n), np.linspace(-0.2, 0.2, veh.n), np.linspace(1.0, 2.0, veh.n)
    st = frames.to_ros(eta, v, a)
    back = frames.from_ros(st.pose, st.twist, st.accel)
    for got, want in zip(back, (eta, v, a)):
        assert np.allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_every_vehicle_declares_its_default_limits_and_the_settings_take_them(name):
    """Finite actuator magnitude and rate limits and a finite T̂ box, declared by the registry entry; a
    parameter file (or a node's parameters) that leaves them out gets them, one given explicitly wins.
    """
    veh = get(name)
    lim = veh.limits
    assert isinstance(lim, DefaultLimits)
    for field in ("u_min", "u_max", "rate_max", "T_min", "T_max"):
        assert all(np.isfinite(getattr(lim, field))), field
    defaults = {f"{group}.{key}": vals for group, d in lim.settings().items() for key, vals in d.items()}
    assert set(defaults) == {k for k in BROADCAST if k.startswith("limits.")} | \
        {f"adaptation.{k}" for k in ("theta_min", "theta_max", "T_min", "T_max")}
    n = veh.n
    for settings in (default_settings(name),
                     from_mapping({"vehicle": name, "reference": {"schedule_values": [0.5] * n}})):
        r = resolve(settings)
        for dotted, vals in defaults.items():
            k = len(names_for(veh, BROADCAST[dotted]))
            assert r.per[dotted] == (tuple(vals) * k if len(vals) == 1 else tuple(vals)), dotted
        assert np.array_equal(r.limits.upper, r.per["limits.u_max"]) and np.array_equal(
            r.bounds.T_lower, r.per["adaptation.T_min"])
    s = from_mapping({"vehicle": name, "limits": {"u_max": [1e3]}, "adaptation": {"T_max": [50.0]},
                      "reference": {"schedule_values": [0.5] * n}})
    assert s.limits.u_max == (1e3,) and s.limits.u_min == tuple(lim.u_min) and s.limits.rate_max == tuple(lim.rate_max)
    assert s.adaptation.T_max == (50.0,) and s.adaptation.theta_min == tuple(lim.theta_min)
    assert s.replace(limits=type(s.limits)()).limits.u_max == (float("inf"),)   # LimitSettings(): unlimited


def test_a_vehicle_must_declare_valid_limits():
    veh = get("vessel_3dof")
    args = (veh.data, veh.spec, veh.plant, veh.embedding, veh.default_setpoint, veh.description)
    with pytest.raises(TypeError, match="limits"):
        Vehicle(*args)
    bad = {"u_min": (-1.0, -1.0), "u_max": (-30.0,), "rate_max": (0.0,), "T_min": (0.0,),
           "theta_max": (1.0,)}                # 2 of 4 actuators; u_max < u_min; rate 0; T_min 0; truth outside
    for field, val in bad.items():
        lim = DefaultLimits(**{**veh.limits.__dict__, field: val})
        with pytest.raises(ValueError, match="vessel_3dof: default limit"):
            Vehicle(*args, limits=lim)


def test_resolved_settings_are_frozen_and_length_checked():
    r = resolve(default_settings("vessel_3dof"))
    with pytest.raises(AttributeError):
        r.sample_time = 1.0
    with pytest.raises(ValueError):
        r.schedule_values[0, 0] = 5.0
    with pytest.raises(TypeError):
        r.true_values["m11"] = 1.0
    bad = default_settings("vessel_3dof").replace(gains=RunSettings().gains.__class__(k_u=(1.0, 2.0)))
    with pytest.raises(SettingsError, match=r"gains.k_u: expected 1 or 4 values, got 2 \(one per main_port, "):
        resolve(bad)


@pytest.mark.lockstep
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_vehicle_through_every_entry_point(name, tmp_path):
    cfg = config_for(name, tmp_path / f"{name}.yaml")
    # 1. reproduce, offline.
    r = run(executable("reproduce") + ["--config", str(cfg), "--out", str(tmp_path / "offline"), "--no-plots",
                                       "--quiet"])
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stdout + r.stderr
    offline = json.loads(Path(r.stdout.strip().splitlines()[-1]).read_text())
    assert list(offline["final_estimates"]) == list(get(name).estimate_names)

    # 2. simulator, controller, reference_publisher and recorder over DDS, lockstep in simulated time.
    domain = new_domain_id()   # disjoint from every other DDS test's, also under xdist
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    mcap = tmp_path / f"{name}.mcap"
    common = ["--ros-args", "--params-file", str(cfg), "-r", f"__ns:=/{name}"]
    sim_time = ["-p", "use_sim_time:=true"]
    starts = [
        ("recorder", sim_time + ["-p", f"output:={mcap}", "-p", f"config_file:={cfg}", "-p", "lockstep:=true",
                                 "-p", "setpoint_source:=topics"]),
        ("controller", sim_time + ["-p", "lockstep:=true", "-p", "setpoint_source:=topics",
                                   "-p", "lockstep_wait_subscribers:=1"]),
        ("reference_publisher", sim_time),
        # the simulator waits for the recorder too: a short run could otherwise end before the recorder's
        # graph poll had seen the state topics (CI once: no odom at all in nomoto_ship.mcap)
        ("simulator", ["-p", "lockstep:=true", "-p", "exit_when_done:=true", "-p", "lockstep_wait_subscribers:=1"]),
    ]
    procs = {}
    logs = {}
    try:
        for exe, extra in starts:
            logs[exe] = open(tmp_path / f"{exe}.log", "w+")
            procs[exe] = subprocess.Popen(executable(exe) + common + extra, env=env, stdout=logs[exe],
                                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        sim = procs["simulator"]
        end = time.monotonic() + RUN_TIMEOUT_S
        while sim.poll() is None and time.monotonic() < end:
            early = [k for k, p in procs.items() if k != "simulator" and p.poll() is not None]
            assert not early, f"{early} exited early"
            time.sleep(0.2)
        assert sim.poll() == 0, f"simulator exit {sim.poll()}"
    finally:
        codes = {}
        for exe in reversed([e for e, _ in starts]):
            p = procs.get(exe)
            if p is None:
                continue
            if p.poll() is None:
                os.killpg(p.pid, 2)           # SIGINT: the recorder finishes and indexes its file
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, 9)
                    p.wait()
            codes[exe] = p.returncode
        outputs = {}
        for exe, f in logs.items():
            f.seek(0)
            outputs[exe] = f.read()
            f.close()
        print("\n".join(f"----- {k} -----\n{v[-3000:]}" for k, v in outputs.items()))
    for exe, text in outputs.items():
        assert "Traceback" not in text, f"{exe}:\n{text[-3000:]}"
    assert codes["recorder"] == 0 and mcap.is_file(), codes

    # 3. the log report of the recorded run.
    r = run(executable("replay") + [str(mcap), "--report", str(tmp_path / "report"), "--no-plots"])
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stdout + r.stderr
    report = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert list(report["final_estimates"]) == list(get(name).estimate_names)
    assert all(np.isfinite(v) for v in report["final_estimates"].values())


@pytest.mark.parametrize("exe", ["simulator", "controller"])
def test_unregistered_vehicle_is_refused_by_the_nodes_without_traceback(exe, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(new_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = run(executable(exe) + ["--ros-args", "-p", "vehicle:=rov_6dof"], timeout=60, env=env)
    assert r.returncode == 2, r.stdout + r.stderr
    out = r.stdout + r.stderr
    assert "invalid parameters: vehicle: " in out and "'rov_6dof'" in out and "Traceback" not in out, out
    assert all(repr(k) in out for k in NAMES), out          # the message lists what is offered


def test_reproduce_refuses_an_unregistered_vehicle(tmp_path):
    cfg = tmp_path / "x.yaml"
    cfg.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"vehicle": "rov_6dof"}}}))
    r = run(executable("reproduce") + ["--config", str(cfg), "--no-plots", "--out", str(tmp_path)], timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "'rov_6dof' is not one of" in r.stderr, r.stderr


def test_colcon_install_space_holds_the_three_top_level_packages():
    """The installed executables import the installed packages: core/nodes, the plant and the data package."""
    try:
        from ament_index_python.packages import get_package_prefix

        prefix = Path(get_package_prefix(PKG))
    except Exception:  # noqa: BLE001 - not installed through colcon
        if UNDER_DEV_SH:
            pytest.fail("no colcon install space")
        pytest.skip("not installed; run `bash scripts/dev.sh test`")
    site = sorted(prefix.glob("lib/python3*/site-packages"))
    assert site, prefix
    for top in ("marine_adaptive_control", "marine_sim", "marine_vehicle_data"):
        assert (site[0] / top / "__init__.py").is_file(), f"{top} not installed under {site[0]}"
    code = ("import marine_vehicle_data, marine_sim.models, marine_adaptive_control.vehicles as v; "
            "print(marine_vehicle_data.__file__); print(sorted(v.REGISTRY))")
    r = run([sys.executable, "-c", code], cwd="/", env=dict(os.environ, PYTHONPATH=str(site[0])))
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0].startswith(str(site[0])), r.stdout


def test_initial_estimates_outside_the_projection_box_are_refused_by_resolution():
    s = from_mapping({"vehicle": "rov_surge", "initial_estimates": {"m": 50.0},
                      "adaptation": {"theta_max": [10.0, 10.0]}})
    with pytest.raises(SettingsError, match="initial estimates lie outside the projection bounds"):
        resolve(s)
    with pytest.raises(SettingsError, match=r"true values \(law: known\)"):
        resolve(s.replace(law="known", initial_estimates={}, true_values={"m": 20.0}))
    resolve(s.replace(initial_estimates={"m": 5.0}))
