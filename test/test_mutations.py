"""Every listed mutation of core/laws.py is caught by the law tests (scripts/mutate_laws.py).

Runs each mutant's law tests in a forked child, two at a time (about a minute on two idle cores).
"""

import importlib.util
from pathlib import Path

import pytest

pytestmark = [pytest.mark.offline, pytest.mark.slow]

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "mutate_laws.py"


def load_script():
    spec = importlib.util.spec_from_file_location("mutate_laws", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow(seconds=165)
def test_every_mutation_of_the_laws_is_caught():
    mod = load_script()
    res = mod.run_all(workers=2)
    passed, info = res["baseline"]
    assert passed, f"the unmutated laws fail the law tests: {info}"
    assert len(res["mutations"]) == len(mod.MUTATIONS) >= 11
    escaped = [name for name, caught, _ in res["mutations"] if not caught]
    assert not escaped, f"mutations not caught: {escaped}"
    errors = [(name, by) for name, _, by in res["mutations"] if str(by).startswith(("error", "child died"))]
    assert not errors, f"mutants that crashed instead of failing a test: {errors}"
