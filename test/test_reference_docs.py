"""docs/reference/ is generated from the code (scripts/generate_reference.py) and must not go stale."""

import dataclasses
import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = "python scripts/generate_reference.py"


def _generator():
    spec = importlib.util.spec_from_file_location("generate_reference", ROOT / "scripts" / "generate_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def generated():
    gen = _generator()
    return gen, gen.generate()


def test_committed_reference_matches_the_code(generated):
    gen, files = generated
    stale = gen.stale(files)
    assert not stale, (f"docs/reference/ is stale ({', '.join(stale)}): run `{REGENERATE}` from the repository "
                       "root and commit the result")


def test_generation_is_deterministic(generated):
    gen, files = generated
    assert gen.generate() == files


def test_reference_covers_every_setting_console_script_and_node_parameter(generated):
    from marine_adaptive_control.runs.settings import RunSettings, parameter_table

    gen, files = generated
    for name, *_ in parameter_table(RunSettings()):
        assert f"`{name}`" in files["parameters.md"], name
    leaves = [f.name for f in dataclasses.fields(RunSettings)]
    for name in leaves:
        assert f"`{name}`" in files["settings.md"], name
    for command, _module, _func in gen.console_scripts():
        assert f"\n## {command}\n" in files["cli.md"], command
    # one option, one node parameter and one topic the generator must have read from the code
    assert "`--from-campaign DIR`" in files["cli.md"]
    assert "`measurement_timeout_s`" in files["parameters.md"]
    assert "| `u_c` | `std_msgs/msg/Float64MultiArray` | `controller` | `simulator` |" in files["topics.md"]
