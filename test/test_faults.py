"""Faults as scenarios (marine_sim/faults.py): the spec strings, the plants and sensors that apply them, the
settings and command-line options that carry them, the logs that record them, and re-learning after a step.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from marine_adaptive_control.core.runner import relearning_time
from marine_adaptive_control.runs.assembly import run, true_values
from marine_adaptive_control.runs.settings import (
    FaultSettings,
    SettingsError,
    config_dir,
    from_mapping,
    load_yaml,
    to_mapping,
)
from marine_sim.faults import FaultError, FaultEvent, parse_fault, parse_schedule
from marine_sim.models.plants import PlantParameterError, RovSurgePlant, Vessel3DOFPlant
from marine_sim.sensors import SensorError, make_suite

pytestmark = pytest.mark.offline


def settings(example, duration, spec=""):
    return load_yaml(config_dir() / f"{example}.yaml").replace(duration_s=duration, faults=FaultSettings(spec))


# -- the spec strings ---------------------------------------------------------------------------------

def test_a_spec_round_trips_and_is_typed():
    e = parse_fault("thrust_loss:t=60,duration=30,loss=1,actuator=2")
    assert e == FaultEvent("thrust_loss", 60.0, 30.0, 2, 1.0)
    assert parse_fault(e.spec()) == e
    assert parse_fault("mass_step: t=150, factor=1.3").magnitude == 1.3
    assert parse_fault("lag_step:t=0,factor=3").target == 0          # actuator 0 by default


@pytest.mark.parametrize("spec,words", [
    ("mass_step", "expected KIND:"), ("gust:t=1", "unknown kind"), ("mass_step:factor=2", "needs t="),
    ("mass_step:t=x,factor=2", "not a number"), ("mass_step:t=1", "needs factor="),
    ("mass_step:t=1,factor=-1", "factor must be > 0"), ("thrust_loss:t=1,loss=1.5", "loss must be in (0, 1]"),
    ("sensor_dropout:t=1,sensor=v", "needs a duration"), ("sensor_dropout:t=1,duration=5", "needs sensor="),
    ("mass_step:t=1,factor=2,actuator=0", "takes"), ("mass_step:t=-1,factor=2", "t must be ≥ 0"),
    ("lag_step:t=1,factor=3,actuator=a", "not an index"), ("mass_step:t=1,t=2,factor=2", "given twice"),
    ("force_step:t=1,force=inf", "finite"),
])
def test_bad_specs_are_refused_naming_the_problem(spec, words):
    with pytest.raises(FaultError, match=None) as exc:
        parse_fault(spec)
    assert words in str(exc.value)


def test_schedule_combines_active_faults():
    sch = parse_schedule(["mass_step:t=10,factor=2", "mass_step:t=20,duration=5,factor=1.5",
                          "thrust_loss:t=0,loss=0.5", "force_step:t=5,force=3",
                          "sensor_dropout:t=1,duration=2,sensor=v"])
    f = sch.plant_at(22.0, 1, 1)
    assert (f.mass, f.effectiveness, f.force) == (3.0, (0.5,), (3.0,))
    assert sch.plant_at(25.0, 1, 1).mass == 2.0                    # the second step has ended
    assert sch.plant_at(0.0, 1, 1).mass == 1.0
    assert sch.sample_lost("v", "v", 1.5) and not sch.sample_lost("v", "v", 3.0)
    assert not sch.sample_lost("eta", "eta", 1.5)
    assert [m[0] for m in sch.onsets()] == sorted(m[0] for m in sch.onsets())


# -- plants and sensors ----------------------------------------------------------------------------------

def test_plant_applies_a_fault_from_its_start():
    plant = RovSurgePlant(m=4.0, d0=1.0, T=1.0, faults=parse_schedule("mass_step:t=1,factor=2"))
    x = plant.initial_state(u0=[1.0])
    plant.set_time(0.0)
    assert plant.measure(x)[2][0] == pytest.approx(0.25)             # v̇ = u/m
    plant.set_time(1.0)
    assert plant.measure(x)[2][0] == pytest.approx(0.125)
    assert plant.current_parameters["m"] == 8.0


def test_a_multi_dof_plant_refuses_what_it_does_not_model():
    with pytest.raises(PlantParameterError, match="one-DOF"):
        Vessel3DOFPlant(faults=parse_schedule("mass_step:t=1,factor=2"))
    with pytest.raises(PlantParameterError, match="actuator 9"):
        Vessel3DOFPlant(faults=parse_schedule("thrust_loss:t=1,loss=1,actuator=9"))
    plant = Vessel3DOFPlant(faults=parse_schedule("thrust_loss:t=1,loss=1,actuator=0"))
    x = plant.initial_state(u0=[1.0, 0.0, 0.0, 0.0])
    plant.set_time(1.0)
    assert np.all(plant.measure(x)[2] == 0.0)                       # the only thrusting actuator has failed


def test_a_dropout_holds_the_last_sample_and_its_age_grows():
    suite = make_suite("rov_surge", "typical", seed=1, faults=parse_schedule("sensor_dropout:t=2,duration=3,sensor=v"))
    ch = suite.channels["v"]                                       # 8 Hz DVL
    before = suite._window(ch, 1.99)
    during = suite._window(ch, 4.0)
    assert list(during) == [max(before)] == [15]                   # 15/8 = 1.875 s: the last before 2 s
    assert suite.ages(4.0)["v"] == pytest.approx(4.0 - 1.875)
    assert list(suite._window(ch, 5.0)) == [40]                    # back at 5 s
    with pytest.raises(SensorError, match="no sensor"):
        make_suite("rov_surge", "typical", faults=parse_schedule("sensor_dropout:t=2,duration=3,sensor=gps"))


# -- settings and the command line -------------------------------------------------------------------

def test_settings_carry_the_schedule_and_refuse_a_bad_one():
    s = settings("rov_speed", 10.0, "mass_step:t=5,factor=1.3; sensor_dropout:t=2,duration=3,sensor=v")
    assert len(s.faults.events) == 2
    assert from_mapping(to_mapping(s)) == s
    assert "faults" not in to_mapping(s.replace(faults=FaultSettings()))   # a fault-free mapping as before
    with pytest.raises(SettingsError, match="faults.schedule"):
        s.replace(faults=FaultSettings("mass_step:t=5"))
    with pytest.raises(SettingsError, match="sensor_dropout needs a sensor profile"):
        run(s)                                                     # the ideal profile has no sampled sensor


def test_reproduce_refuses_a_bad_fault_with_exit_2(tmp_path):
    done = subprocess.run([sys.executable, "-m", "marine_adaptive_control.cli.reproduce", "--fault",
                           "mass_step:t=1,factor=-2", "--out", str(tmp_path), "--no-plots"],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert "factor must be > 0" in done.stderr


def test_reproduce_records_the_schedule(tmp_path):
    from marine_adaptive_control.cli import reproduce
    assert reproduce.main(["--example", "rov_speed", "--duration", "20", "--fault", "mass_step:t=10,factor=1.3",
                           "--out", str(tmp_path), "--no-plots", "--quiet"]) == 0
    summary = json.loads(next(tmp_path.rglob("summary.json")).read_text())
    assert summary["settings"]["faults"]["schedule"] == "mass_step:t=10,factor=1.3"


# -- the offline log ---------------------------------------------------------------------------------------

def test_offline_log_records_each_onset():
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from marine_adaptive_control.logs.offline_log import write_run_log
    s = settings("rov_speed", 5.0, "thrust_loss:t=1.05,duration=2,loss=1")
    log = run(s)
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        path = write_run_log(Path(d) / "run.mcap", log, vehicle="rov_surge", actuator_names=["propeller"],
                             namespace="/rov", faults=s.faults.events)
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            got = [(m.log_time, msg.status[0].message, msg.status[0].level)
                   for _, _, m, msg in reader.iter_decoded_messages(topics=["/rov/fault_events"])]
    assert [g[1] for g in got] == ["began: thrust_loss:t=1.05,duration=2,loss=1.0,actuator=0",
                                   "ended: thrust_loss:t=1.05,duration=2,loss=1.0,actuator=0"]
    assert [g[0] for g in got] == [1_100_000_000, 3_100_000_000]   # the samples the plant applied them at
    assert [g[2] for g in got] == [1, 0]                            # WARN, OK


# -- re-learning after a parameter step ------------------------------------------------------------------

#: Re-learning target [s]: every estimate within 5 % of the new truth (ideal sensors).
RELEARN_TARGET_S = 60.0
STEPS = ("mass_step:t=150,factor=1.3", "mass_step:t=150,factor=0.7", "damping_step:t=150,factor=1.3")


def relearn(example, spec, profile="ideal", tol=0.05, duration=300.0, estimator=None):
    s = settings(example, duration, spec)
    log = run(s, sensors=profile, estimator=estimator)
    tv = true_values(s)
    f = s.faults.events.plant_at(150.0, 1, 1)
    m, d, T = tv.values()
    est = np.column_stack([log["theta_hat"], log["T_hat"]])
    pre = est[log["t"] < 150.0][-1]
    before = np.max(np.abs(pre - np.array([m, d, T])) / np.array([m, d, T]))
    return relearning_time(log["t"], est, [m * f.mass, d * f.damping, T * f.lag[0]], 150.0, tol), before


@pytest.mark.slow
@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
@pytest.mark.parametrize("spec", STEPS)
def test_estimates_relearn_a_parameter_step_within_the_target(example, spec):
    """Ideal sensors (the paper's law, constant gains): converged before the step, back within 5 % of the new
    truth within 60 s of it (measured 6.5-20.1 s, docs/notes/faults.md).
    """
    t, before = relearn(example, spec)
    assert before < 0.05
    assert t is not None and t <= RELEARN_TARGET_S, t


def test_relearning_time_measures_from_the_step():
    t = np.arange(0.0, 10.0, 1.0)
    est = np.where(t < 6.0, 1.0, 2.0)[:, None]
    assert relearning_time(t, est, [2.0], 4.0, 0.05) == 2.0
    assert relearning_time(t, est, [1.0], 4.0, 0.05) is None


# -- the change detector ---------------------------------------------------------------------------------

def test_the_detector_is_off_unless_asked_for():
    """Off in the paper's law and (until it is silent over the wide harsh campaigns, docs/notes/faults.md) in the
    real-sensor preset; a preset that names one gives it to the one-DOF vehicles only.
    """
    from dataclasses import replace

    from marine_adaptive_control.core.estimator_config import CHANGE_DETECTOR, PAPER, REAL_SENSORS
    from marine_adaptive_control.runs.assembly import estimator_config
    assert PAPER.change_detector is None
    with_detector = replace(REAL_SENSORS, change_detector=CHANGE_DETECTOR)
    for vehicle, mode in (("rov_surge", "velocity"), ("nomoto_ship", "position")):
        assert estimator_config(vehicle, mode, "typical").change_detector is None
        assert estimator_config(vehicle, mode, "typical", preset=with_detector).change_detector == CHANGE_DETECTOR
    assert estimator_config("bluerov2_heavy", "position", "typical", preset=with_detector).change_detector is None


def with_detector(config):
    from dataclasses import replace

    from marine_adaptive_control.core.estimator_config import CHANGE_DETECTOR
    return replace(config, change_detector=CHANGE_DETECTOR)


def detections(example, profile, duration, spec=""):
    got = []
    log = run(settings(example, duration, spec), sensors=profile, controller_hook=got.append, estimator=with_detector)
    return got[0].changes_detected, log


@pytest.mark.slow
@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
@pytest.mark.parametrize("profile", ["typical", "harsh"])
def test_the_detector_is_silent_over_fault_free_runs(example, profile):
    """Over the shipped examples' fault-free runs under every real profile, 600 s (4× the shipped duration), the
    detector (switched on) never fires: their results are those without it.
    """
    fired, log = detections(example, profile, 600.0)
    assert fired == 0
    assert np.all(np.isfinite(log["theta_hat"]))


@pytest.mark.slow
@pytest.mark.parametrize("spec,without", [("mass_step:t=150,factor=1.3", 113.5), ("mass_step:t=150,factor=0.7", 153.5)])
def test_typical_sensors_relearn_a_mass_step_with_the_detector(spec, without):
    """The ROV under ``typical`` sensors: with the gain decay alone a mass step is re-learned (every estimate within
    10 %) in 113.5 / 153.5 s; with the detector, which fires once, within the 60 s target (measured 19.9 / 19.6 s,
    docs/notes/faults.md).
    """
    t, _ = relearn("rov_speed", spec, "typical", 0.10, estimator=with_detector)
    assert t is not None and t <= RELEARN_TARGET_S, t
    s = settings("rov_speed", 300.0, spec)
    log = run(s, sensors="typical")                                # the shipped preset: no detector
    f = s.faults.events.plant_at(150.0, 1, 1)
    m, d, T = true_values(s).values()
    slow = relearning_time(log["t"], np.column_stack([log["theta_hat"], log["T_hat"]]), [m * f.mass, d, T],
                           150.0, 0.10)
    assert slow is None or slow > RELEARN_TARGET_S
    assert detections("rov_speed", "typical", 300.0, spec)[0] == 1


def test_detector_settings_are_validated_and_it_arms_only_on_a_decayed_gain():
    from marine_adaptive_control.core.change_detector import ChangeDetector
    from marine_adaptive_control.core.errors import GainError
    with pytest.raises(GainError, match="long_s"):
        ChangeDetector(10.0, 5.0, 0.01, 3.0)
    with pytest.raises(GainError, match="arm_gain"):
        ChangeDetector(10.0, 100.0, 0.01, 3.0, arm_gain=0.0)
    det = ChangeDetector(1.0, 10.0, 0.01, 3.0, arm_gain=0.2)
    assert det.armed(np.array([1.0, 0.5, 0.2])).tolist() == [False, False, True]
    means = det.start((2,))
    theta = np.array([4.0, 1.0])
    for _ in range(20):                      # a persistent push: 0.5 % of the first estimate per sample at γ = 0.2
        means, fired = det.step(means, theta, theta * np.array([1.005, 1.0]), 0.1, 0.2, det.armed(0.2))
    assert fired
    means, fired = det.step(det.start((2,)), theta, theta * np.array([1.005, 1.0]), 0.1, 0.5, det.armed(0.5))
    assert not fired                          # not armed
