"""The estimator's configuration: one frozen, validated value, its presets, and no controller changed after it is built.

``core/estimator_config.EstimatorConfig`` holds every switch of the estimator; ``assembly.estimator_config`` gives
the real-sensor preset per vehicle and profile (the vehicle's own overrides are data in its module); a controller
takes it in its constructor and exposes it read-only; a setting the preset replaces is reported.
"""

import dataclasses
import os
import re
from pathlib import Path

import numpy as np
import pytest

from marine_adaptive_control.core.controller import CONFIG_SETTINGS, SampledController
from marine_adaptive_control.core.errors import GainError
from marine_adaptive_control.core.estimator_config import (
    PAPER,
    REAL_SENSORS,
    EstimatorConfig,
    EstimatorOverrides,
    HeadingBiasConfig,
    IdentifierConfig,
    PositionObserverConfig,
    SampleInstantFeedbackConfig,
    gradient_time_constant_law,
)
from marine_adaptive_control.core.protection import GainDecay
from marine_adaptive_control.runs import assembly
from marine_adaptive_control.runs.settings import config_dir, load_yaml

pytestmark = pytest.mark.offline

ROOT = Path(__file__).resolve().parents[1]
#: what a controller builds from its configuration (read-only attributes besides CONFIG_SETTINGS)
BUILT = ("config", "adaptation_filter", "actuator_observer", "position_observer", "rate_observer",
         "time_constant_update", "time_constant_identifier")


def _presets():
    """(name, config, vehicle, mode) of every preset the package ships."""
    out = [("paper", PAPER, None, None)]
    for vehicle, mode in (("rov_surge", "velocity"), ("nomoto_ship", "position"), ("nomoto_ship", "velocity"),
                          ("rov_surge", "position")):
        for profile in ("typical", "harsh", "custom"):
            out.append((f"{vehicle}-{mode}-{profile}", assembly.estimator_config(vehicle, mode, profile), vehicle,
                        mode))
    for adaptive in (True, False):
        out.append((f"bluerov2_heavy-adaptive={adaptive}",
                    assembly.estimator_config("bluerov2_heavy", "position", adaptive=adaptive), "bluerov2_heavy",
                    "position"))
    return out


@pytest.mark.parametrize("name,config,vehicle,mode", _presets(), ids=[p[0] for p in _presets()])
def test_every_preset_is_a_valid_frozen_value(name, config, vehicle, mode):
    assert isinstance(config, EstimatorConfig)
    assert dataclasses.replace(config) == config                 # validates again, the same value
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.dead_zone = 0.1   # refused: a frozen value
    if vehicle is not None:
        one_dof = vehicle != "bluerov2_heavy"
        assert config.adaptation_regressor == "desired" and config.time_constant_feedback == "raw"
        # one DOF: T̂ from the identifier where the profile measures the actuator with noise, else the model
        assert (config.identifier is not None or config.saturation_error_model) == one_dof
        assert (config.position_observer is not None) == (mode == "position")


def test_the_paper_preset_is_the_paper_law():
    assert PAPER == EstimatorConfig()
    assert (PAPER.adaptation_regressor, PAPER.filter_T_s, PAPER.gain_decay, PAPER.identifier,
            PAPER.actuator_observer_gain, PAPER.position_observer, PAPER.rate_observer_gain,
            PAPER.time_constant_rate_power, PAPER.saturation_error_model) == ("measured", 0.0, None, None, None,
                                                                              None, None, 0.0, False)
    s = load_yaml(config_dir() / "ship_heading.yaml")
    assert assembly.run_estimator(s, "ideal") == assembly.settings_estimator(s)
    assert dataclasses.replace(assembly.settings_estimator(s), freeze_on_saturation=True,
                               excitation_threshold=0.0) == PAPER


def test_the_heading_observer_figures_derive_from_the_ship_profile_bit_for_bit():
    """The compass σ, the gyro's σ, rate and bias come from marine_sim.sensors.TYPICAL (``harsh`` keeps them)."""
    h = assembly.heading_bias_config("nomoto_ship")
    assert (h.fix_sigma, h.gyro_sigma, h.gyro_rate_hz, h.bias_walk, h.bias_prior) == (0.005, 0.002, 50.0, 9.5e-6,
                                                                                        0.002)
    for profile in ("typical", "harsh"):
        assert assembly.estimator_config("nomoto_ship", "position", profile).position_observer.heading == h
    model = h.model(0.1)
    assert model.sigma_rate == 0.002 / np.sqrt(5.0) and model.sigma_bias_step == 9.5e-6 * np.sqrt(0.1)


def test_the_identifier_noise_comes_from_the_profile_or_the_setting():
    ident = assembly.identifier_config("nomoto_ship", "typical")
    assert ident.noise_variance(0.1) == 0.002 ** 2 / 2
    assert assembly.identifier_config("nomoto_ship", "harsh").feedback_sigma == 0.006
    assert assembly.identifier_config("nomoto_ship", "typical", 0.004).noise_variance(0.1) == 0.004 ** 2 / 2
    assert assembly.identifier_config("nomoto_ship", "ideal") is None
    assert assembly.identifier_config("nomoto_ship", "custom") is None
    # a multi-DOF vehicle has none whatever its profile (T̂ by its own update)
    assert assembly.estimator_config("bluerov2_heavy", "position").identifier is None


@pytest.mark.parametrize("change,match", [
    ({"adaptation_regressor": "noisy"}, "adaptation_regressor"),
    ({"rate_saturation": "guessed"}, "rate_saturation"),
    ({"time_constant_feedback": "both"}, "time_constant_feedback"),
    ({"dead_zone": -0.1}, "dead_zone"),
    ({"excitation_threshold": float("nan")}, "excitation_threshold"),
    ({"filter_T_s": "3"}, "filter_T_s"),
    ({"freeze_on_saturation": 1}, "freeze_on_saturation"),
    ({"actuator_observer_gain": 1.5}, "actuator_observer_gain"),
    ({"rate_observer_gain": 0.0}, "rate_observer_gain"),
    ({"theta_filter_cap": 0.0}, "theta_filter_cap"),
    ({"time_constant_rate_power": -1.0}, "time_constant_rate_power"),
    ({"gain_decay": (40.0, 15.0, 0.05)}, "gain_decay"),
    ({"identifier": IdentifierConfig(0.999, 1.0, 0.05, 0.002, 20.0), "saturation_error_model": True},
     "saturation error model"),
])
def test_replace_with_a_bad_value_is_refused(change, match):
    with pytest.raises(GainError, match=match):
        dataclasses.replace(assembly.estimator_config("nomoto_ship", "position"), **change)


def test_the_parts_validate_their_values():
    with pytest.raises(GainError, match="exactly one"):
        PositionObserverConfig(gain=0.3, time_constants_s=(1.0,))
    with pytest.raises(GainError, match="gain"):
        PositionObserverConfig(gain=(0.3, 1.2))
    with pytest.raises(GainError, match="fix_sigma"):
        HeadingBiasConfig(0.0, 0.002, 50.0, 9.5e-6, 0.002)
    with pytest.raises(GainError, match="forgetting"):
        IdentifierConfig(1.5, 1.0, 0.05, 0.002, 20.0)
    with pytest.raises(GainError, match="filter_s"):
        SampleInstantFeedbackConfig(filter_s=-1.0)
    with pytest.raises(GainError, match="floor"):
        GainDecay(1.0, 1.0, 0.0)
    with pytest.raises(GainError, match="not estimator settings"):
        EstimatorOverrides(always={"observer_gain": 0.05})
    with pytest.raises(GainError, match="one-DOF"):
        EstimatorConfig(saturation_error_model=True).check_vehicle(3, 3)


def test_the_real_sensor_preset_is_a_validated_value_that_can_be_varied():
    ship = assembly.estimator_config("nomoto_ship", "position", "custom")
    assert ship.rate_observer_gain == REAL_SENSORS.rate_observer_gain("typical") == 0.5
    slower = dataclasses.replace(REAL_SENSORS, rate_observer_gain_by_profile={"typical": 0.2})
    assert assembly.estimator_config("nomoto_ship", "position", "harsh", preset=slower).rate_observer_gain == 0.2
    for change, match in (({"position_observer_gain": 2.0}, "position_observer_gain"),
                          ({"common": {"observer_gain": 0.3}}, "not estimator settings"),
                          ({"by_mode": {"velocity": {}}}, "modes"),
                          ({"default_profile": "harsh", "rate_observer_gain_by_profile": {"typical": 0.5}},
                           "default_profile"),
                          ({"identifier_forgetting": 0.0}, "forgetting"),
                          ({"common": {"dead_zone": -1.0}}, "dead_zone")):
        with pytest.raises(GainError, match=match):
            dataclasses.replace(REAL_SENSORS, **change)
    with pytest.raises(GainError, match="mode"):
        assembly.estimator_config("nomoto_ship", "heading")


def test_the_bluerov2_overrides_are_data_beside_the_vehicle():
    """The BlueROV2's real-sensor estimator: the shared preset with its vehicle module's overrides."""
    from marine_adaptive_control.vehicles import bluerov2_heavy, get

    assert get("bluerov2_heavy").real_sensor_estimator is bluerov2_heavy.REAL_SENSOR_ESTIMATOR
    assert get("nomoto_ship").real_sensor_estimator == EstimatorOverrides()
    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml")
    base = assembly.settings_estimator(s)
    adaptive = assembly.estimator_config("bluerov2_heavy", "position", base=base, adaptive=True)
    known = assembly.estimator_config("bluerov2_heavy", "position", base=base, adaptive=False)
    assert (adaptive.filter_T_s, adaptive.filter_theta_s, adaptive.rate_observer_gain) == (3.0, 0.0, None)
    assert adaptive.position_observer.time_constants_s == bluerov2_heavy.POSITION_OBSERVER_TAU_S
    assert adaptive.freeze_on_saturation == base.freeze_on_saturation                 # its settings' freeze
    assert adaptive.actuator_observer_gain == 0.05 and adaptive.gain_decay == GainDecay(100.0, 25.0, 0.1)
    assert adaptive.sample_instant_feedback == SampleInstantFeedbackConfig(0.0, True)
    assert known.actuator_observer_gain == 0.3 and known.gain_decay is None and known.sample_instant_feedback is None
    assert adaptive.projected_feedforward and known.projected_feedforward
    with pytest.raises(GainError, match="sensors"):   # the sample-instant update reads the run's sensor suite
        assembly.make_controller(s, config=adaptive)


def test_gradient_time_constant_law_is_the_law_before_the_identifier():
    ship = assembly.estimator_config("nomoto_ship", "position")
    g = gradient_time_constant_law(ship, "position")
    assert g.identifier is None and g.saturation_error_model and g.gain_decay == GainDecay(60.0, 15.0, 0.05)
    rov = gradient_time_constant_law(assembly.estimator_config("rov_surge", "velocity"), "velocity")
    assert rov.saturation_error_model and rov.gain_decay == assembly.estimator_config("rov_surge",
                                                                                      "velocity").gain_decay
    blue = assembly.estimator_config("bluerov2_heavy", "position")
    assert not gradient_time_constant_law(blue, "position").saturation_error_model


def test_a_controller_refuses_a_configuration_change_after_it_is_built():
    s = load_yaml(config_dir() / "ship_heading.yaml")
    config = assembly.estimator_config(s.vehicle, s.mode)
    ctrl = assembly.make_controller(s, config=config)
    assert ctrl.config is config
    for name in CONFIG_SETTINGS + BUILT:
        with pytest.raises(AttributeError):
            setattr(ctrl, name, getattr(ctrl, name))
    assert ctrl.gain_decay == config.gain_decay and ctrl.rate_observer.gain == config.rate_observer_gain
    assert set(CONFIG_SETTINGS) <= {f.name for f in dataclasses.fields(EstimatorConfig)}
    with pytest.raises(GainError, match="EstimatorConfig"):
        SampledController(ctrl.law, ctrl.reference, ctrl.theta_hat, ctrl.T_hat, config={"dead_zone": 0.1})


def test_no_code_writes_a_controller_setting_from_outside():
    """Over the package, scripts, bench and tests: no ``<object>.<setting> = …`` of an estimator setting or built
    part, except a class's own ``self.…`` (the batch core builds its own from the configuration), text in string
    literals, and a line marked ``# refused:`` (a test that the write raises).
    """
    names = sorted(set(CONFIG_SETTINGS + BUILT) | {f.name for f in dataclasses.fields(EstimatorConfig)})
    pattern = re.compile(r"\b(?!self\b)[A-Za-z_]\w*(?:\.\w+)*\.(" + "|".join(names) + r")\s*=(?!=)")
    found = []
    for folder in ("marine_adaptive_control", "scripts", "bench", "test"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                code = re.sub(r'"[^"]*"|\'[^\']*\'', '""', line).split("#", 1)[0]
                if pattern.search(code) and "setattr" not in code and "# refused:" not in line:
                    found.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert found == [], "\n".join(found)


def test_a_setting_the_preset_replaces_is_reported():
    s = load_yaml(config_dir() / "ship_heading.yaml")
    base = assembly.settings_estimator(s)
    assert base.freeze_on_saturation is True
    for profile in ("typical", "harsh"):
        lines = assembly.overridden_settings(base, assembly.run_estimator(s, profile), profile)
        assert len(lines) == 1 and lines[0].startswith("adaptation.freeze_on_saturation = true is replaced by false")
        assert profile in lines[0]
    assert assembly.overridden_settings(base, assembly.run_estimator(s, "ideal"), "ideal") == []
    unfrozen = s.replace(adaptation=dataclasses.replace(s.adaptation, freeze_on_saturation=False))
    assert assembly.overridden_settings(assembly.settings_estimator(unfrozen),
                                        assembly.run_estimator(unfrozen, "typical"), "typical") == []
    blue = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml")
    bbase = assembly.settings_estimator(blue)
    assert assembly.overridden_settings(bbase, assembly.estimator_config("bluerov2_heavy", "position", base=bbase),
                                        "typical") == []                             # it keeps its settings' freeze


def test_the_controller_node_logs_and_summarises_a_replaced_setting():
    """In-process node (private domain, no DDS peers): ``sensors: typical`` on the ship replaces
    ``adaptation.freeze_on_saturation``; the node says so in its summary (and logs it at start); ``ideal`` does not.
    """
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    os.environ["ROS_DOMAIN_ID"] = str(new_domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from marine_adaptive_control.ros.nodes.controller import ControllerNode

    for profile, replaced in (("typical", True), ("ideal", False)):
        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "ship_heading.yaml"),
                         "-p", f"sensors:={profile}"], context=ctx)
        try:
            node = ControllerNode(context=ctx)
            try:
                assert node.ctrl.config.freeze_on_saturation is (not replaced)
                assert ("adaptation.freeze_on_saturation = true is replaced by false" in node.summary()) is replaced
                assert bool(node.replaced_settings) is replaced
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
