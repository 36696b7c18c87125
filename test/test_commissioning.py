"""Commissioning from a rough model: the description's validation, the derivation's identities, the written
parameter file as reproduce, the settings loader and the controller's parameter validation read it, and a real
closed loop of the frigate-class ship from the rough start of the worked example (docs/guides/your-own-vehicle.md).
"""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from marine_adaptive_control.cli import commission as commission_cli
from marine_adaptive_control.cli import reproduce as reproduce_cli
from marine_adaptive_control.core.commissioning import BOX_MARGIN, CommissioningError
from marine_adaptive_control.runs.assembly import run
from marine_adaptive_control.runs.commissioning import (
    DescriptionError,
    commission,
    description_from_mapping,
    load_description,
    params_text,
)
from marine_adaptive_control.runs.settings import load_yaml
from marine_adaptive_control.runs.vehicle_settings import resolve

pytestmark = pytest.mark.offline

ROOT = Path(__file__).resolve().parent.parent
FRIGATE = ROOT / "config" / "commissioning" / "frigate.yaml"
USV = ROOT / "config" / "commissioning" / "usv_surge.yaml"
FRIGATE_TRUTH = {"m": 150.0, "d": 5.56, "T": 1.0}   # K = 0.18 1/s, T = 27 s, rudder servo 1 s


def frigate_data():
    return yaml.safe_load(FRIGATE.read_text())


def test_same_description_gives_the_same_file(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    assert commission_cli.main([str(FRIGATE), "-o", str(a)]) == 0
    assert commission_cli.main([str(FRIGATE), "-o", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert params_text(commission(load_description(FRIGATE))) == a.read_text()


@pytest.mark.parametrize("path", [FRIGATE, USV])
def test_written_file_is_what_the_settings_loader_reads(tmp_path, path):
    c = commission(load_description(path))
    out = tmp_path / "params.yaml"
    out.write_text(params_text(c))
    loaded = load_yaml(out)
    assert loaded == c.settings
    r = resolve(loaded)
    theta0, T0 = (np.array(x) for x in r.initial_vectors())
    assert r.bounds.contains(theta0, T0)


def scaled(data, factor):
    """The same vehicle with inertia, damping and the actuator's magnitude and rate limits × factor."""
    data = copy.deepcopy(data)
    for k in ("m", "d"):
        data["parameters"][k]["value"] *= factor
    for k in ("u_min", "u_max", "rate_max"):
        data["actuator"][k] *= factor
    return data


def test_a_vehicle_scaled_in_mass_and_damping_gets_the_predicted_gains():
    """m, d and the limits × 10: τ_v, ω_b, λ, K_u, the reference and the program are the same; K, Γ and the box
    scale × 10 (u = m ẍ + d ẋ is × 10 for the same trajectory), α × 1/100 (u̇_d² × 100).
    """
    # the frigate and a vessel a tenth of it (× 10 from there: the frigate × 10 would exceed the true-value range
    # the nodes accept for this kind, m ≤ 1000)
    base = commission(description_from_mapping(scaled(frigate_data(), 0.1))).design
    big = commission(description_from_mapping(frigate_data())).design
    same = ("tau_v", "bandwidth", "lam", "k_u", "omega_ref", "rate_limit", "T_min", "T_max", "adaptation_time",
            "repeat_period")
    for name in same:
        assert getattr(big, name) == pytest.approx(getattr(base, name), rel=1e-9), name
    assert big.schedule_values == base.schedule_values
    assert big.k == pytest.approx(10.0 * base.k, rel=1e-9)
    assert big.gamma == pytest.approx(tuple(10.0 * g for g in base.gamma), rel=1e-9)
    assert big.alpha == pytest.approx(base.alpha / 100.0, rel=1e-9)
    assert big.theta_min == pytest.approx(tuple(10.0 * x for x in base.theta_min), rel=1e-12)
    assert big.theta_max == pytest.approx(tuple(10.0 * x for x in base.theta_max), rel=1e-12)
    assert big.worst_command == pytest.approx(10.0 * base.worst_command, rel=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_the_box_contains_the_truth_whenever_it_lies_within_the_stated_uncertainty(seed):
    rng = np.random.default_rng(seed)
    data = frigate_data()
    factors = {}
    for k in ("m", "d"):
        f = float(rng.uniform(1.2, 4.0))
        data["parameters"][k] = {"value": float(data["parameters"][k]["value"] * rng.uniform(0.5, 2.0)), "factor": f}
        factors[k] = f
    fT = float(rng.uniform(1.2, 4.0))
    data["actuator"]["time_constant"] = {"value": float(rng.uniform(0.5, 4.0)), "factor": fT}
    r = resolve(commission(description_from_mapping(data)).settings)
    rough = {k: data["parameters"][k]["value"] for k in ("m", "d")}
    T = data["actuator"]["time_constant"]["value"]
    for end in (-1.0, 1.0):          # the truth at either end of the stated range, and inside it
        for inside in (1.0, 0.999, 0.5):
            theta = np.array([rough[k] * factors[k] ** (end * inside) for k in ("m", "d")])
            assert r.bounds.contains(theta, np.array([T * fT ** (end * inside)]))
    # the margin is the stated one, no more: the box ends at the stated range × BOX_MARGIN (the file rounds to six
    # significant digits)
    assert r.bounds.theta_upper[0] == pytest.approx(rough["m"] * factors["m"] * BOX_MARGIN, rel=1e-5)
    assert r.bounds.T_lower[0] == pytest.approx(T / fT / BOX_MARGIN, rel=1e-5)


@pytest.mark.slow(seconds=20)
def test_the_frigate_learns_every_parameter_from_the_rough_start_with_ideal_sensors(tmp_path):
    """The worked example: m̂ = 300, d̂ = 11.1, T̂ = 3 s (truth 150, 5.56, 1 s); every estimate within 5 % from
    15 τ_v = 405 s on (measured: 138 s, docs/notes/commissioning.md), without saturating the rudder.
    """
    out = tmp_path / "frigate_params.yaml"
    assert commission_cli.main([str(FRIGATE), "-o", str(out)]) == 0
    tau_v = FRIGATE_TRUTH["m"] / FRIGATE_TRUTH["d"]
    s = load_yaml(out)
    s = s.replace(true_values=dict(FRIGATE_TRUTH), duration_s=20 * tau_v)
    log = run(s)
    t = np.asarray(log["t"])
    est = np.column_stack([np.asarray(log["theta_hat"]), np.asarray(log["T_hat"])])
    err = np.abs(est / np.array([FRIGATE_TRUTH[k] for k in ("m", "d", "T")]) - 1.0)
    after = t >= 15 * tau_v
    assert np.all(err[after] <= 0.05), err[after].max(axis=0)
    assert np.any(err[t <= 10.0] > 0.5)          # it started far off (a check that can fail)
    uc = np.asarray(log["u_c"])[:, 0]
    assert np.max(np.abs(uc)) < s.limits.u_max[0]


@pytest.mark.slow(seconds=15)
def test_reproduce_accepts_the_written_file(tmp_path, capsys):
    out = tmp_path / "frigate_params.yaml"
    assert commission_cli.main([str(FRIGATE), "-o", str(out)]) == 0
    rc = reproduce_cli.main(["--example", "ship_heading", "--config", str(out), "--true", "m=150", "d=5.56", "T=1",
                             "--duration", "60", "--out", str(tmp_path / "repro"), "--no-plots", "--quiet"])
    assert rc in (0, None)
    summary = json.loads((tmp_path / "repro" / "ship_heading" / "summary.json").read_text())
    assert summary["true_values"] == FRIGATE_TRUTH
    assert summary["settings"]["gains"]["k"] == list(load_yaml(out).gains.k)


@pytest.mark.parametrize("path,example", [(FRIGATE, "ship_heading"), (USV, "rov_speed")])
def test_campaign_accepts_the_written_file(tmp_path, path, example):
    """The campaign's own reading of --config (settings, example, batch core), without starting a cluster."""
    from marine_adaptive_control.cli import campaign as campaign_cli

    out = tmp_path / "params.yaml"
    assert commission_cli.main([str(path), "-o", str(out)]) == 0
    # ranges whose every initial estimate (truth × initial factor) lies in the box: 0.25 … 4 × the rough model
    args = campaign_cli.build_parser().parse_args(["--example", example, "--config", str(out), "--runs", "4",
                                                   "--true-range", "0.5:2", "--initial-range", "0.5:2",
                                                   "--out", str(tmp_path / "campaign")])
    definition, base, cfg = campaign_cli.resolve(args)
    assert base.gains == load_yaml(out).gains
    assert cfg == out


def test_the_controller_parameter_validation_accepts_the_written_file(tmp_path):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.node import Node

    from marine_adaptive_control.ros.ros_params import SettingsParameters
    from marine_adaptive_control.runs import live_gains

    out = tmp_path / "frigate_params.yaml"
    assert commission_cli.main([str(FRIGATE), "-o", str(out)]) == 0
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    try:
        node = Node("commissioning_params_test", context=ctx, cli_args=["--ros-args", "--params-file", str(out)],
                    start_parameter_services=False, enable_rosout=False)
        try:
            sp = SettingsParameters(node, check=lambda s: live_gains.check(s, strict=True))
            assert sp.settings == load_yaml(out)
            assert sp.unknown_overrides() == []
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def with_change(path, value):
    data = frigate_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize("path,value,message", [
    (("vehicle",), "bluerov2_heavy", "vehicle: 'bluerov2_heavy': commissioning covers the scalar kinds only"),
    (("vehicle",), "submarine", "not a registered vehicle"),
    (("parameters", "d"), None, "parameters: nomoto_ship needs exactly ['d', 'm']"),
    (("parameters", "m", "factor"), 0.5, "parameters.m.factor: the truth lies in [value/f, value·f], so f ≥ 1"),
    (("parameters", "m", "value"), -3.0, "parameters.m.value: must be > 0"),
    (("actuator", "u_min"), 0.1, "actuator: need u_min < 0 < u_max"),
    (("actuator", "rate_max"), "fast", "actuator.rate_max: expected a finite number"),
    (("actuator", "time_constant"), None, "actuator.time_constant: expected a mapping"),
    (("sensors", "gps"), {"rate_hz": 1.0, "sigma": 1.0}, "sensors.gps: unknown quantity"),
    (("sensors", "u"), None, "sensors: the controller needs ['u'] measured"),
    (("setpoints", "step"), 4.0, "setpoints.step: ±4 lies outside"),
    (("sample_rate_hz",), 0.0, "sample_rate_hz: must be > 0"),
    (("nominal_speed",), 1.0, "nominal_speed: only for a speed-controlled kind"),
    (("colour",), "grey", "colour: unknown key"),
])
def test_bad_descriptions_get_clear_errors(path, value, message):
    with pytest.raises(DescriptionError) as exc:
        description_from_mapping(with_change(path, value))
    assert message in str(exc.value)


def test_the_cli_refuses_a_bad_description_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(with_change(("actuator", "u_max"), None)))
    out = tmp_path / "params.yaml"
    assert commission_cli.main([str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "actuator.u_max: missing" in err
    assert not out.exists()


def test_no_design_fits_is_refused_with_the_reason(tmp_path, capsys):
    """A speed range whose lowest speed the thrust cannot hold for the worst damping in the box."""
    data = yaml.safe_load(USV.read_text())
    data["setpoints"] = {"lower": 1.9, "upper": 2.0}
    with pytest.raises(CommissioningError, match="above the top speed the thrust can hold"):
        commission(description_from_mapping(data))
    bad = tmp_path / "usv.yaml"
    bad.write_text(yaml.safe_dump(data))
    assert commission_cli.main([str(bad), "-o", str(tmp_path / "p.yaml")]) == 2
    assert "above the top speed" in capsys.readouterr().err


def test_a_rough_model_the_nodes_would_refuse_is_refused_with_the_reason():
    """The nodes check true_values (here the rough model) against the kind's physical range."""
    data = frigate_data()
    data["parameters"]["m"]["value"] = 5000.0
    data["actuator"]["u_max"] = data["actuator"]["rate_max"] = 50.0
    data["actuator"]["u_min"] = -50.0
    with pytest.raises(CommissioningError, match=r"true_values\.m: 5000 is outside"):
        commission(description_from_mapping(data))


def test_help_names_the_output_option(capsys):
    with pytest.raises(SystemExit) as exc:
        commission_cli.main(["--help"])
    assert exc.value.code == 0
    assert "--output" in capsys.readouterr().out


def test_the_reference_never_needs_more_than_the_stated_fraction_of_the_rudder():
    """The derivation's claim, checked on the reference model itself: along the program, the worst vehicle in the
    stated box (corners of m, d, T) needs |u_d + T u̇_d| ≤ 60 % of ±30° and |u̇_d| ≤ 60 % of 10°/s.
    """
    from marine_adaptive_control.core.commissioning import COMMAND_FRACTION
    from marine_adaptive_control.core.reference import ReferenceModel, SetpointSchedule

    desc = load_description(FRIGATE)
    c = commission(desc)
    s, h = c.settings, c.settings.sample_time
    ref = ReferenceModel(1, s.reference.omega, 1.0, s.reference.rate_limit, s.reference.lower, s.reference.upper, h,
                         angular=[True], x0=[0.0])
    r = resolve(s)      # the file's reference.program, compiled to its schedule
    sched = SetpointSchedule(r.schedule_times, r.schedule_values, r.repeat_period)
    traj = []
    for k in range(int(round(r.repeat_period / h))):
        traj.append([float(a[0]) for a in ref.outputs()])
        ref.advance(sched(k * h))
    _, xd, xdd, xddd = np.array(traj).T
    worst_u, worst_rate = 0.0, 0.0
    for m in (desc.parameters["m"].low, desc.parameters["m"].high):
        for d in (desc.parameters["d"].low, desc.parameters["d"].high):
            for T in (desc.time_constant.low, desc.time_constant.high):
                ud, udot = m * xdd + d * xd, m * xddd + d * xdd
                worst_u = max(worst_u, float(np.max(np.abs(ud + T * udot))))
                worst_rate = max(worst_rate, float(np.max(np.abs(udot))))
    assert worst_u <= COMMAND_FRACTION * desc.u_max * 1.01
    assert worst_rate <= COMMAND_FRACTION * desc.rate_max * 1.01
    assert worst_u >= 0.5 * COMMAND_FRACTION * desc.u_max     # and it uses the budget (not needlessly slow)
    assert math.isclose(c.design.worst_command, COMMAND_FRACTION * desc.u_max, rel_tol=1e-3)
