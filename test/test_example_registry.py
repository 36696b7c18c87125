"""The example registry: every example declared once, every entry point reading it, and no code elsewhere
deciding by an example's or a vehicle's name.

* each entry agrees with its parameter file (example, vehicle, mode) and with its vehicle (a 6-DOF
  vehicle runs ideal sensors only over ROS and takes pose set-points; the batch core's vehicles are the
  batching examples');
* the commands' choices and defaults are the registry's (and are what they were before the registry);
* the registry module imports the standard library only (no ROS, no ``cli``, no numpy);
* :func:`test_no_code_branches_on_an_example_or_vehicle_name` scans the package sources (ast): outside the
  registry and each vehicle's own modules, a string equal to an example's or a vehicle's name may not be
  compared with, tested for membership, used as a dict key or listed in a tuple / list / set display.
"""

import ast
import dataclasses
import importlib
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import marine_vehicle_data
from marine_adaptive_control.runs import example_registry as reg
from marine_adaptive_control.runs.batch_runs import BATCH_VEHICLES
from marine_adaptive_control.runs.settings import read_parameter_file
from marine_adaptive_control.vehicles import REGISTRY, VehicleFrames

pytestmark = pytest.mark.offline

REPO = Path(__file__).resolve().parent.parent
#: The package sources scanned for name branches.
SOURCE_ROOTS = ("marine_adaptive_control", "marine_sim", "marine_vehicle_data")
def _vehicle_names():
    names = set(REGISTRY)
    for mod in pkgutil.iter_modules(marine_vehicle_data.__path__):
        data = getattr(importlib.import_module(f"marine_vehicle_data.{mod.name}"), "DATA", None)
        if data is not None:
            names.add(data.name)
    return names


VEHICLE_NAMES = frozenset(_vehicle_names())
NAMES = frozenset(reg.EXAMPLES) | VEHICLE_NAMES


def _allowed(rel: str) -> bool:
    if rel == "marine_adaptive_control/runs/example_registry.py":
        return True
    parent, stem = rel.rsplit("/", 1)[0], Path(rel).stem
    return stem in VEHICLE_NAMES and parent in ("marine_adaptive_control/vehicles", "marine_sim/models",
                                                "marine_vehicle_data")


def _is_name(node) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in NAMES


def _names_in(node) -> list:
    """Name constants of ``node`` itself or, for a tuple / list / set display, of its elements."""
    if _is_name(node):
        return [node]
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [e for e in node.elts if _is_name(e)]
    return []


def name_branches(source: str, rel: str) -> list:
    """``"file:line: what"`` for every comparison, membership test, dict key, match case or tuple / list /
    set display that holds an example's or a vehicle's name.
    """
    hits = []
    for node in ast.walk(ast.parse(source, rel)):
        found, what = [], None
        if isinstance(node, ast.Compare):
            found = [c for operand in [node.left] + node.comparators for c in _names_in(operand)]
            what = "compared with"
        elif isinstance(node, ast.Dict):
            found = [k for k in node.keys if k is not None and _is_name(k)]
            what = "a dict key"
        elif isinstance(node, ast.MatchValue):
            found = _names_in(node.value)
            what = "a match case"
        elif isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            found = _names_in(node)
            what = "listed in a hand-kept collection"
        hits += [f"{rel}:{c.lineno}: {c.value!r} {what}" for c in found]
    return sorted(set(hits), key=lambda h: (h.split(":")[0], int(h.split(":")[1]), h))


def _sources():
    for root in SOURCE_ROOTS:
        for path in sorted((REPO / root).rglob("*.py")):
            yield path.relative_to(REPO).as_posix(), path.read_text()


def test_no_code_branches_on_an_example_or_vehicle_name():
    hits = [h for rel, text in _sources() if not _allowed(rel) for h in name_branches(text, rel)]
    assert not hits, ("code outside the example registry and the vehicles' own modules decides by a name; make "
                      "it data on the registry entry (example_registry.Example) or on the vehicle "
                      "(vehicles.Vehicle, its parameter_names, its regressor's batch_damping, its data's "
                      "typical_sensors ...):\n" + "\n".join(hits))


@pytest.mark.parametrize("source, expected", [
    ('if vehicle == "rov_surge":\n    pass\n', ["'rov_surge' compared with"]),
    ('ok = example in ("bluerov2_heavy",)\n', ["'bluerov2_heavy' compared with",
                                               "'bluerov2_heavy' listed in a hand-kept collection"]),
    ('NS = {"rov_speed": "/rov"}\n', ["'rov_speed' a dict key"]),
    ('DEFAULTS = ["ship_heading", "x"]\n', ["'ship_heading' listed in a hand-kept collection"]),
    ('match kind:\n    case "nomoto_ship":\n        pass\n', ["'nomoto_ship' a match case"]),
    ('example: str = "rov_speed"\nhelp = "see rov_speed"\nx = d.get("rov_speed")\n', []),
])
def test_the_scan_finds_each_kind_of_name_branch(source, expected):
    found = [h.split(": ", 1)[1] for h in name_branches(source, "x.py")]
    assert found == expected


def test_the_scan_allows_only_the_registry_and_the_vehicles_own_modules():
    assert _allowed("marine_adaptive_control/runs/example_registry.py")
    assert _allowed("marine_adaptive_control/vehicles/rov_surge.py")
    assert _allowed("marine_sim/models/bluerov2_heavy.py")
    assert _allowed("marine_vehicle_data/nomoto_ship.py")
    assert not _allowed("marine_adaptive_control/vehicles/__init__.py")
    assert not _allowed("marine_sim/models/plants.py")
    assert not _allowed("marine_adaptive_control/cli/run_examples.py")
    assert not _allowed("marine_adaptive_control/rov_speed.py")   # an example's name is not a vehicle module


@pytest.mark.parametrize("name", sorted(reg.EXAMPLES))
def test_each_entry_agrees_with_its_parameter_file_and_vehicle(name):
    e = reg.get(name)
    assert e.name == name and e.vehicle in REGISTRY
    path = e.config_path()
    assert path.is_file(), path
    doc = read_parameter_file(path)
    assert (doc["example"], doc["vehicle"], doc["mode"]) == (name, e.vehicle, e.mode)
    assert set(e.offline_only_keys) <= set(doc)
    spatial = VehicleFrames(e.vehicle).spatial
    # the windowed sensor streams over ROS carry planar blocks only; a 6-DOF pose set-point is one pose
    assert e.ros_sensors == (("ideal",) if spatial else reg.SENSOR_PROFILES)
    assert e.pose_setpoints == spatial
    assert (e.campaign == "batch") == (e.vehicle in BATCH_VEHICLES)
    assert set(e.campaign_sensors) <= set(e.sensors) and set(e.ros_sensors) <= set(e.sensors)


@pytest.mark.parametrize("name", reg.campaign_examples())
def test_campaigns_accept_the_entrys_sensor_profiles_only(name):
    from types import SimpleNamespace

    from marine_adaptive_control.campaigns.campaign_cluster import resolve
    from marine_adaptive_control.campaigns.campaign_space import make_definition
    from marine_adaptive_control.runs.settings import SettingsError

    e = reg.get(name)
    args = SimpleNamespace(example=name, config=None, set=[], duration=1.0, runs=1, true_range=["1:1"],
                           initial_range=None, seed=0, sensors="ideal")
    definition, base, path = resolve(args)
    assert path == e.config_path() and definition["example"] == name
    for profile in reg.SENSOR_PROFILES:
        kw = dict(runs=1, true_range=["1:1"], initial_range=None, seed=0, sensors=profile)
        if profile in e.campaign_sensors:
            assert make_definition(name, base, **kw)["sensors"] == profile
        else:
            with pytest.raises(SettingsError, match="sensors only"):
                make_definition(name, base, **kw)


def test_entries_are_frozen_and_checked():
    e = reg.get("rov_speed")
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.namespace = "/other"
    for bad in (dict(mode="sideways"), dict(campaign="grid"), dict(summary="poem"), dict(sensors=("foggy",)),
                dict(namespace="rov"), dict(ros_duration_s=0.0), dict(config="/abs/rov_speed.yaml")):
        with pytest.raises(ValueError, match="example rov_speed"):
            dataclasses.replace(e, **bad)
    with pytest.raises(reg.UnknownExampleError, match="unknown example 'nope'"):
        reg.get("nope")


def test_commands_offer_what_they_offered_before_the_registry():
    """The choices and defaults of reproduce, campaign, tune and run_examples, read from the registry."""
    from marine_adaptive_control.cli import campaign, reproduce, run_examples, tune
    from marine_adaptive_control.ros import main_job

    def action(parser, dest):
        return next(a for a in parser._actions if a.dest == dest)

    assert reg.NAMES == ("bluerov2_heavy", "rov_speed", "ship_heading", "vessel_position", "vessel_velocity")
    assert reg.campaign_examples() == ("rov_speed", "ship_heading", "bluerov2_heavy")
    assert reg.campaign_examples("batch") == ("rov_speed", "ship_heading")
    assert reg.main_job_examples() == ("rov_speed", "ship_heading", "bluerov2_heavy")
    assert {n: e.namespace for n, e in reg.EXAMPLES.items()} == {
        "rov_speed": "/rov", "ship_heading": "/ship", "vessel_velocity": "/vessel", "vessel_position": "/vessel",
        "bluerov2_heavy": "/bluerov2"}
    assert {n: e.ros_duration_s for n, e in reg.EXAMPLES.items() if e.ros_duration_s} == {"bluerov2_heavy": 150.0}
    assert main_job.example_config("bluerov2_heavy").relative_to(reg.get("rov_speed").config_path().parent) \
        == Path("offline/bluerov2_heavy.yaml")
    parsers = {"reproduce": None, "campaign": campaign.build_parser(), "tune": tune.build_parser()}
    assert tuple(action(parsers["campaign"], "example").choices) == reg.campaign_examples()
    assert tuple(action(parsers["tune"], "example").choices) == reg.campaign_examples("batch")
    for p in (parsers["campaign"], parsers["tune"]):
        assert action(p, "example").default == "rov_speed"
    with pytest.raises(SystemExit):   # reproduce and run_examples build their parsers in main
        reproduce.main(["--example", "nope"])
    with pytest.raises(SystemExit):
        run_examples.main(["--examples", "nope"])


def test_run_examples_refuses_a_profile_the_nodes_do_not_run(capsys, tmp_path):
    from marine_adaptive_control.cli import run_examples

    with pytest.raises(SystemExit):
        run_examples.main(["--examples", "bluerov2_heavy", "--sensors", "typical", "--out", str(tmp_path)])
    assert "bluerov2_heavy runs over ROS with --sensors ideal only (6-DOF vehicles)" in capsys.readouterr().err


def test_the_registry_imports_the_standard_library_only():
    code = ("import sys, json; import marine_adaptive_control.runs.example_registry as r; "
            "r.get('rov_speed').config_path(); "
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'rclpy', 'yaml', 'marine_adaptive_control', 'marine_sim'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert json.loads(out.stdout) == ["marine_adaptive_control", "marine_adaptive_control.runs",
                                      "marine_adaptive_control.runs.example_registry",
                                      "marine_adaptive_control.runs.package_data"]
