"""Live gain checks (live_gains.py): the sampled loop's stability bound, without building a controller."""

import dataclasses

import numpy as np
import pytest

from marine_adaptive_control.core import controller as core_controller
from marine_adaptive_control.core import stability
from marine_adaptive_control.runs import examples, live_gains
from marine_adaptive_control.runs.settings import SettingsError

pytestmark = pytest.mark.offline


@pytest.fixture
def rov(example_settings):
    return example_settings("rov_speed")


def with_gains(s, **g):
    return s.replace(gains=dataclasses.replace(s.gains, **g))


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_shipped_gains_are_within_the_bound(example, example_settings):
    s = example_settings(example)
    assert live_gains.violations(s, live_gains.controller_gains(s)) == []
    got, want = live_gains.check(s), examples.make_controller(s).law.gains
    for f in dataclasses.fields(got):
        assert np.array_equal(getattr(got, f.name), getattr(want, f.name)), f.name


@pytest.mark.parametrize("k_u", [15.0, 20.0, 50.0])
def test_destabilising_k_u_is_refused_with_the_bound(rov, k_u):
    with pytest.raises(SettingsError, match=r"stability bound: K_u\[0\] = %g: .*need K_u < 4\.36" % k_u):
        live_gains.check(with_gains(rov, k_u=(k_u,)))
    # the number the reason gives is the bound's own
    bound = stability.max_actuator_gain(0.1, 0.05, 10.0, hold_correction=True)
    assert live_gains.check(with_gains(rov, k_u=(0.99 * bound,)))
    with pytest.raises(SettingsError):
        live_gains.check(with_gains(rov, k_u=(1.01 * bound,)))


def test_huge_gamma_is_refused_and_non_strict_only_checks_the_form(rov):
    bad = with_gains(rov, gamma=(1e6,))
    with pytest.raises(SettingsError, match="Gamma: the Euler step of .* overshoots"):
        live_gains.check(bad)
    assert live_gains.check(bad, strict=False).Gamma[0, 0] == 1e6
    with pytest.raises(SettingsError, match="gains.gamma: expected 1 or 2 values, got 3"):
        live_gains.check(with_gains(rov, gamma=(1.0, 2.0, 3.0)), strict=False)


def test_smallest_inertia_is_that_of_the_projection_box(example_settings):
    rov = example_settings("rov_speed")
    assert live_gains.smallest_inertia(rov).tolist() == [[0.5]]       # θ_min's m in config/rov_speed.yaml
    # the 3-DOF vessel's box corner (a coupling term down to −100) is no vehicle: the initial estimates' M
    vessel = example_settings("vessel_velocity")
    i = examples.initial_estimates(vessel)
    assert live_gains.smallest_inertia(vessel).tolist() == [[i["m11"], 0.0, 0.0], [0.0, i["m22"], i["m23"]],
                                                            [0.0, i["m23"], i["m33"]]]


def test_no_controller_is_built(rov, monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("a controller was built")
    monkeypatch.setattr(examples, "make_controller", refuse)
    monkeypatch.setattr(core_controller.SampledController, "__init__", refuse)
    live_gains.check(rov)
    with pytest.raises(SettingsError):
        live_gains.check(with_gains(rov, k_u=(20.0,)))
