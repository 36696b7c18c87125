"""Shared pytest fixtures for marine_adaptive_control, and how the suite is spread over pytest-xdist workers.

``bash scripts/dev.sh test`` runs ``pytest -n N --dist loadgroup --no-loadscope-reorder`` (N = the CPU count,
at most 4). Under xdist, every test gets an ``xdist_group`` here:

* the tests that run ROS nodes over DDS in wall-clock time (:data:`DDS_MODULES`, and any module using
  ``ros_processes.Processes`` but those of :data:`NOT_DDS_MODULES`) share one group, so they run one
  after another on one worker: their 10 Hz rate, latency and loss-window checks never compete with
  another such test. Every DDS test takes its ROS_DOMAIN_ID from ``ros_processes.new_domain_id``,
  disjoint across workers;
* the tests of :data:`SPREAD_MODULES` (slow, independent, no costly module fixture) get no group, so the
  workers share them out test by test;
* every other module is one group, so its module-scoped fixtures are built once, not once per worker.

The work is queued longest first (the DDS group, then the tests and modules of :data:`QUEUE_FIRST` in
their order, then the rest), so no long test starts last. A worker lowers its CPU priority (by
:data:`CPU_WORKER_NICENESS`) before its first test outside the DDS group, so the node processes of the DDS
tests, which start at the normal priority, are not starved by the CPU-bound tests beside them. The DDS
group mostly waits (10 Hz runs in wall-clock time), so ``scripts/dev.sh test`` starts one worker more than
there are CPUs: the CPU-bound tests keep every core busy meanwhile, at a priority low enough (nice 15 and,
on Linux, the SCHED_IDLE class) that a DDS process needing a core gets it.
Without xdist nothing is changed: same tests, same order, same priority.
"""

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

DDS_GROUP = "ros_dds"
#: Modules whose ROS node processes run in wall-clock time and are checked for rates, latencies or loss windows
#: (besides those using ``ros_processes.Processes``). Lockstep-only DDS tests (test_main_job,
#: test_vehicle_registry) are not timing-sensitive: they run beside the others, at the lowered priority.
#: test_hardening_e2e borrows test_nodes_e2e's fixtures instead of importing Processes, so it is named here:
#: beside the CPU-bound tests its nodes inherited the worker's nice 15, and its u_c-band check under a
#: 200 Hz second state source failed (u_c 1.64 against a band of [0.957, 1.031]).
DDS_MODULES = frozenset({"test_nodes_e2e", "test_recorder_replay", "test_launch", "test_hardening_e2e"})
#: Modules that use ``ros_processes.Processes`` for processes other than ROS nodes (test_campaign: a Dask
#: scheduler and workers): not timing-sensitive, so they run beside the DDS group instead of lengthening it.
NOT_DDS_MODULES = frozenset({"test_campaign"})
#: Slow modules of independent tests (Hypothesis 10,000-case properties, long closed loops, the mutants, the
#: registry walk's lockstep runs, each in its own domain): no group, the workers share them out test by test.
SPREAD_MODULES = frozenset({"test_properties", "test_node_properties", "test_drift", "test_lyapunov",
                            "test_closed_loop", "test_reproduce_cli", "test_mutations", "test_closed_loop_sensors",
                            "test_vehicle_registry"})
#: What is queued right after the DDS group, longest first: a test (``module::name``) or a module (its tests
#: in their own order, one unit if the module is a group), placed at its first match. The rest follows in
#: collection order. (From CPU seconds per test measured on 2 cores: the first, Hypothesis generating 10,000
#: nested mappings, is the longest single test by far, about twice the next, and so must not start late.)
QUEUE_FIRST = (
    "test_properties::test_settings_from_mapping_never_escapes",
    "test_mutations",             # the mutants' law tests, two forked children at a time (about a minute)
    "test_node_properties",       # 10,000 messages through the controller node's callbacks
    "test_properties",
    "test_drift",
    "test_lyapunov",
    "test_main_job",
    "test_vehicle_registry",
    "test_closed_loop",
    "test_closed_loop_sensors",
    "test_campaign",
    "test_log_report",
    "test_reproduce_cli",
    "test_mcap_limits",
    "test_mcap_io",
    "test_batch",
)
#: How much a worker lowers its priority (``os.nice``) once it runs CPU-bound (non-DDS) tests.
CPU_WORKER_NICENESS = 15
_niced = False


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root, which is also the ament_python package's source directory."""
    return REPO_ROOT


def _uses_dds(module) -> bool:
    name = module.__name__.rpartition(".")[2]
    processes = getattr(module, "Processes", None)
    return name in DDS_MODULES or (getattr(processes, "__module__", None) == "ros_processes"
                                   and name not in NOT_DDS_MODULES)


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist: group the tests (see the module docstring) and queue the longest work first."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    rank = {}
    for item in items:
        module = getattr(item, "module", None)
        name = module.__name__.rpartition(".")[2] if module is not None else item.nodeid.partition("::")[0]
        test = f"{name}::{item.nodeid.partition('::')[2]}"
        if module is not None and _uses_dds(module):
            group, rank[item.nodeid] = DDS_GROUP, 0
        else:
            group = None if name in SPREAD_MODULES else name     # no group: one test, one unit
            rank[item.nodeid] = 1 + next((i for i, key in enumerate(QUEUE_FIRST)
                                          if key == name or test == key or test.startswith(key + "[")),
                                         len(QUEUE_FIRST))
        if group is not None and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: rank[item.nodeid])   # stable: each module keeps its own order


@pytest.fixture(autouse=True)
def _cpu_bound_tests_yield_to_dds(request):
    """Under pytest-xdist, lower this worker's priority once before its first test outside the DDS group.

    The DDS group is the first work a worker can get, so its node processes inherit the normal
    priority; the lowered priority carries over to what a worker starts later (one way: only root could
    raise it again).
    """
    global _niced
    marker = request.node.get_closest_marker("xdist_group")
    in_dds = marker is not None and (marker.args[:1] == (DDS_GROUP,) or marker.kwargs.get("name") == DDS_GROUP)
    if os.environ.get("PYTEST_XDIST_WORKER") and not in_dds and not _niced:
        _niced = True
        try:
            os.nice(CPU_WORKER_NICENESS)
        except OSError:   # not permitted here: run at the normal priority
            pass
        # Linux: the idle scheduling class, below every nice level (a weight of about 3 against a nice-0
        # process's 1024; nice 15 alone left the wall-clock DDS tests' nodes short of CPU under the
        # 200 Hz floods of test_hardening_e2e / test_nodes_e2e: u_c outside its band, a 116 ms period).
        # Lowering the class needs no privilege; children inherit it.
        if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
            try:
                os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            except OSError:
                pass
    yield
