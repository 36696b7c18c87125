"""Shared pytest fixtures for marine_adaptive_control, and how the suite is spread over pytest-xdist workers.

Every test module marks itself (``pytestmark``) with the markers registered in pytest.ini, and a test
may add its own (a test's ``dds`` or ``lockstep`` overrides its module's ``offline``):

* what it runs, one of: ``offline`` (no ROS 2 node processes; rclpy in the test process is fine),
  ``dds`` (ROS 2 node processes over DDS in wall-clock time), ``lockstep`` (ROS 2 node processes over DDS
  in simulated-time lockstep, deterministic). A test with none of them is a collection error;
* what it costs: ``slow`` for seconds of CPU or more (long closed loops, 10,000-case Hypothesis
  properties, the mutants, campaigns, the registry's lockstep walk).

``bash scripts/dev.sh test --fast`` runs the offline tests that are not slow
(``-m "not dds and not lockstep and not slow"``): the inner loop.

``bash scripts/dev.sh test`` runs ``pytest -n N --dist loadgroup --no-loadscope-reorder`` (N = the CPU
count, at most 4, plus one). Under xdist, every test gets an ``xdist_group`` from its markers:

* ``dds`` tests share one group, so they run one after another on one worker and never compete with
  each other (each takes its ROS_DOMAIN_ID from ``ros_processes.new_domain_id``, disjoint across
  workers). That worker mostly waits (10 Hz runs in wall-clock time), hence the one worker more than
  there are CPUs;
* ``slow`` and ``lockstep`` tests get no group: the workers share them out test by test;
* every other module is one group, so its module-scoped fixtures are built once, not once per worker.

The work is queued longest first: the ``dds`` group, then the ``slow`` and ``lockstep`` tests (longest
first by the durations of the last run kept in pytest's cache, when there is one; on a fresh clone the
longest few carry their measured cost, ``pytest.mark.slow(seconds=...)``), then the rest in collection
order. No worker changes its priority: the ``dds`` tests judge what the machine's load cannot
change (lockstep runs, the nodes' own counters), so they need no CPU kept free for them, and a worker
niced or in the idle scheduling class would stall behind any other busy process on the machine.
Without xdist nothing is changed: same tests, same order.
"""

import os
from pathlib import Path

import pytest

from marine_adaptive_control.runs.settings import config_dir, load_yaml

REPO_ROOT = Path(__file__).resolve().parent.parent

DDS_GROUP = "ros_dds"
#: Where the durations of the last run are kept in pytest's cache (``.pytest_cache``), by test id [s].
DURATIONS_KEY = "marine_adaptive_control/durations"
#: Markers whose tests are spread test by test (no group) and queued right after the ``dds`` group.
SPREAD_MARKERS = ("slow", "lockstep")
#: What a test runs: every test carries at least one of these (its own or its module's ``pytestmark``).
KIND_MARKERS = ("offline", "dds", "lockstep")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root, which is also the ament_python package's source directory."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def example_settings():
    """``example_settings(name, **changes)``: the shipped ``config/<name>.yaml`` as RunSettings, with
    ``changes`` applied by ``RunSettings.replace`` (e.g. ``example_settings("rov_speed", duration_s=5.0)``).
    """
    def load(name, **changes):
        s = load_yaml(config_dir() / f"{name}.yaml")
        return s.replace(**changes) if changes else s

    return load


def _rank(item, durations):
    """(queue position, -duration) of a test: the ``dds`` group first, then the spread tests, then the rest.

    A spread test's duration: the last run's (pytest's cache), else its ``slow(seconds=...)`` (measured on
    the longest tests, for a fresh clone, which has no cache), else 0.
    """
    if item.get_closest_marker("dds") is not None:
        return 0, 0.0
    if any(item.get_closest_marker(m) is not None for m in SPREAD_MARKERS):
        slow = item.get_closest_marker("slow")
        hint = float(slow.kwargs.get("seconds", 0.0)) if slow is not None else 0.0
        return 1, -durations.get(item.nodeid, hint)
    return 2, 0.0


def pytest_collection_modifyitems(config, items):
    """Every test says what it runs; under pytest-xdist: group the tests by their markers (see the module
    docstring) and queue the longest work first.
    """
    unmarked = [item.nodeid for item in items if not any(item.get_closest_marker(m) for m in KIND_MARKERS)]
    if unmarked:
        raise pytest.UsageError(f"{len(unmarked)} test(s) without any of the markers {', '.join(KIND_MARKERS)} "
                                f"(give the module a pytestmark, see test/conftest.py): {', '.join(unmarked[:5])}")
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    cache = getattr(config, "cache", None)
    durations = (cache.get(DURATIONS_KEY, {}) if cache is not None else {}) or {}
    for item in items:
        queue, _ = _rank(item, durations)
        group = DDS_GROUP if queue == 0 else None if queue == 1 else item.nodeid.partition("::")[0]
        if group is not None and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(group))
    # stable: each module keeps its own order; every worker reads the same cache, so collects the same order
    items.sort(key=lambda item: _rank(item, durations))


#: How much a ``dds`` test raises its worker's priority (``os.nice(-DDS_PRIORITY_BOOST)``), where permitted.
DDS_PRIORITY_BOOST = 5
_boosted = False


@pytest.fixture(autouse=True)
def _dds_tests_get_a_core_when_they_wake(request):
    """Under pytest-xdist: raise the worker's priority for a ``dds`` test (see the module docstring), and
    lower it back to the normal one for any other test.
    """
    global _boosted
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        yield
        return
    dds = request.node.get_closest_marker("dds") is not None
    if dds and not _boosted:
        try:
            os.nice(-DDS_PRIORITY_BOOST)
            _boosted = True
        except OSError:   # not permitted (not root): the normal priority
            pass
    elif not dds and _boosted:
        os.nice(DDS_PRIORITY_BOOST)   # lowering one's priority is always permitted
        _boosted = False
    yield


_durations = {}


def pytest_runtest_logreport(report):
    """Sum each test's setup, call and teardown times (in the xdist controller: the workers' reports)."""
    _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session):
    """Keep the durations for the next run's queue (by the controller only, not by each xdist worker)."""
    cache = getattr(session.config, "cache", None)
    if cache is None or os.environ.get("PYTEST_XDIST_WORKER") or not _durations:
        return
    kept = cache.get(DURATIONS_KEY, {}) or {}
    kept.update({k: round(v, 3) for k, v in _durations.items()})
    cache.set(DURATIONS_KEY, kept)
