"""The actuator identifier (core/actuator_identifier.py): its model against the servo, its sensitivity against
finite differences, its information identity, convergence without and with noise, and mutations of it.

The mutations at the end are applied to the module's source and each must fail one of the checks above.
"""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

from marine_adaptive_control.core import actuator_identifier as ai
from marine_adaptive_control.core.errors import GainError

pytestmark = [pytest.mark.offline, pytest.mark.slow]

H = 0.1
RATE = 0.0872665          # the ship's rudder: 5 deg/s
SOURCE = Path(ai.__file__).read_text()


def servo(u, u_c, T, rate, h=H, n=4000):
    """The plant's servo u̇ = clip((u_c − u)/T, ±rate) over one hold, integrated in n RK4 steps (independent of
    the module's closed form).
    """
    dt = h / n

    def f(x):
        return np.clip((u_c - x) / T, -rate, rate)

    for _ in range(n):
        k1 = f(u)
        k2 = f(u + 0.5 * dt * k1)
        k3 = f(u + 0.5 * dt * k2)
        k4 = f(u + dt * k3)
        u = u + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return u


def commands(rng, n, scale):
    """A command sequence that visits all three cases of the model: small moves, rate-limited ones, long ramps."""
    steps = rng.choice([0.0, 1.0, 3.0, 12.0], size=n, p=[0.4, 0.3, 0.2, 0.1]) * rng.normal(0.0, scale, n)
    out = np.empty(n)
    c = 0.0
    for j in range(n):               # mean-reverting, so the command does not rest on the rudder's limit
        c = 0.97 * c + steps[j]
        out[j] = c
    return np.clip(out, -0.6, 0.6)


def check_model_matches_the_servo(mod):
    """û⁺ of predict equals the integrated servo in the linear, the mixed and the ramp case."""
    for T, u0, u_c in ((0.5, 0.0, 0.02), (0.1, 0.0, 0.05), (0.3, 0.1, -0.2), (2.0, -0.3, 0.5), (0.1, 0.0, 0.001)):
        ident = mod.ActuatorIdentifier(1e-6)
        st = ident.start(np.array([u0]))
        nxt = mod.ActuatorIdentifier.predict(st, np.array([u_c]), np.array([T]), np.array([RATE]), H)
        assert nxt.u_model[0] == pytest.approx(servo(u0, u_c, T, RATE), abs=1e-9), (T, u0, u_c)


def check_sensitivity_is_the_derivative(mod):
    """ψ after 30 held commands equals the central difference ∂û/∂T̂ of the chained model (all three cases)."""
    rng = np.random.default_rng(3)
    u_cs = commands(rng, 30, 0.02)
    for T in (0.1, 0.4, 2.5):
        def chain(T_hat):
            st = mod.ActuatorIdentifier(1e-6).start(np.array([0.0]))
            for u_c in u_cs:
                st = mod.ActuatorIdentifier.predict(st, np.array([u_c]), np.array([T_hat]), np.array([RATE]), H)
            return st

        dT = 1e-6 * T
        fd = (chain(T + dT).u_model[0] - chain(T - dT).u_model[0]) / (2 * dT)
        assert chain(T).psi[0] == pytest.approx(fd, rel=1e-5, abs=1e-9), T


def check_information_identity(mod):
    """With λ = 1 and no cap, the scalar RLS is exact in information form: 1/P = 1/P₀ + Σ (T̂ψ)²/R."""
    rng = np.random.default_rng(5)
    R, P0, T_hat = 4e-6, 0.7, np.array([0.3])
    ident = mod.ActuatorIdentifier(R, forgetting=1.0, prior_variance=P0, max_step=10.0)
    st = ident.start(np.array([0.0]))
    info = 1.0 / P0
    u = 0.0
    for u_c in commands(rng, 200, 0.01):
        st = mod.ActuatorIdentifier.predict(st, np.array([u_c]), T_hat, np.array([RATE]), H)
        u = servo(u, u_c, 0.25, RATE, n=200)
        psi_log = st.psi[0] * T_hat[0]
        _, st = ident.update(st, np.array([u]), T_hat, np.array([False]))
        info += psi_log * psi_log / R
    assert 1.0 / st.P[0] == pytest.approx(info, rel=1e-9)


def identify(mod, T, T0, n, sigma=0.0, seed=0, model_rate=RATE):
    """T̂ (k,) after n samples of the estimator on k servos of time constants T (k,) (rate limit RATE) from T̂₀ (k,):
    commands of the three kinds, feedback noise σ (the estimator's R = σ², at least the 0.002 rad feedback's), the
    model's rate limit ``model_rate``.
    """
    T, T_hat = np.asarray(T, float), np.asarray(T0, float)
    k = T.size
    rng = np.random.default_rng(seed)
    u_cs = np.stack([commands(rng, n, 0.01) for _ in range(k)], axis=1)
    noise = rng.normal(0.0, 1.0, (n, k)) * sigma
    ident = mod.ActuatorIdentifier(max(sigma * sigma, 4e-6))
    u = np.zeros(k)
    st = ident.start(u)
    rate, model = np.full(k, RATE), np.full(k, model_rate)
    for j in range(n):
        st = mod.ActuatorIdentifier.predict(st, u_cs[j], T_hat, model, H)
        u = servo(u, u_cs[j], T, rate, n=200)
        step, st = ident.update(st, u + noise[j], T_hat, np.zeros(k, bool))
        T_hat = T_hat + H * mod.log_step_to_rate(T_hat, step, H)
    return T_hat


def check_noise_free_convergence(mod):
    """Noise-free, from 0.25× and 4× the truth, for T = 0.1 s (h/T = 1) to 5 s (h/T = 0.02, the wide campaign space's
    range): within 1 % after 300 s (measured: 0.75 % at worst, T = 5 s from 0.25 T; 1.4 % at 150 s for T ≤ 3 s, while
    the forgetting factor lets go of the far start's linearisations).
    """
    T = np.repeat([0.1, 0.5, 3.0, 5.0], 2)
    T0 = T * np.tile([0.25, 4.0], 4)
    est = identify(mod, T, T0, 3000)
    np.testing.assert_allclose(est, T, rtol=1e-2)


def check_unbiased_under_noise(mod):
    """A fast rudder (T = 0.12 s) with 0.002 rad feedback noise: the mean of 4 runs within 1 % of T."""
    est = identify(mod, np.full(4, 0.12), np.full(4, 0.06), 3000, sigma=0.002, seed=1)
    assert np.mean(est) == pytest.approx(0.12, rel=0.01), est


CHECKS = (check_model_matches_the_servo, check_sensitivity_is_the_derivative, check_information_identity,
          check_noise_free_convergence, check_unbiased_under_noise)


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
def test_identifier(check):
    check(ai)


def test_without_the_rate_limit_in_the_model_a_fast_rudder_is_biased_high():
    """The mechanism the rate-limited model removes (docs/notes/campaign-targets.md, "T̂ from the actuator channel"): a
    fast rudder spends part of its intervals at the limit; a model without the limit reads the slower motion as a larger
    T.
    """
    est = identify(ai, np.full(2, 0.12), np.full(2, 0.06), 3000, model_rate=np.inf)
    assert (est > 1.03 * 0.12).all(), est
    np.testing.assert_allclose(identify(ai, np.full(2, 0.12), np.full(2, 0.06), 3000), 0.12, rtol=2e-3)


def test_skip_restarts_the_model_and_keeps_the_variance():
    ident = ai.ActuatorIdentifier(1e-6)
    st = ai.IdentifierState(np.array([0.1, 0.2]), np.array([0.3, -0.4]), np.array([0.5, 0.6]))
    step, nxt = ident.update(st, np.array([0.15, 0.25]), np.array([1.0, 1.0]), np.array([True, False]))
    assert step[0] == 0.0 and step[1] != 0.0
    assert nxt.u_model[0] == 0.15 and nxt.psi[0] == 0.0 and nxt.P[0] == 0.5
    assert nxt.u_model[1] == 0.2 and nxt.P[1] < 0.6


@pytest.mark.parametrize("kwargs", [dict(noise_variance=0.0), dict(noise_variance=float("nan")),
                                    dict(noise_variance=1e-6, forgetting=0.0),
                                    dict(noise_variance=1e-6, forgetting=1.5),
                                    dict(noise_variance=1e-6, prior_variance=-1.0),
                                    dict(noise_variance=1e-6, max_step=0.0)])
def test_bad_settings_are_refused_with_their_name(kwargs):
    with pytest.raises(GainError, match="ActuatorIdentifier"):
        ai.ActuatorIdentifier(**kwargs)


def test_no_rate_limit_is_the_plain_exponential():
    st = ai.ActuatorIdentifier(1e-6).start(np.array([0.0]))
    nxt = ai.ActuatorIdentifier.predict(st, np.array([1.0]), np.array([0.5]), np.array([np.inf]), H)
    assert nxt.u_model[0] == pytest.approx(1.0 - np.exp(-H / 0.5), rel=1e-15)
    assert np.isfinite(nxt.psi).all()


#: (name, exact text in core/actuator_identifier.py, replacement): each must fail one of CHECKS
MUTATIONS = (
    ("flip ∂û/∂T̂ (linear)", "-e0 * E * h / (T_hat * T_hat)", "e0 * E * h / (T_hat * T_hat)"),
    ("drop ψ's propagation", "du * state.psi + dT", "dT"),
    ("no rate limit in the model", "linear = a0 <= rate * T_hat", "linear = a0 <= np.inf * T_hat"),
    ("drop (1 + c/T̂) of the mixed case", "(1.0 + c / T_hat)", "1.0"),
    ("ψ not scaled to ln T̂", "psi_log = psi * T_hat ", "psi_log = psi "),
    ("flip P's update", "(P - K * psi_log * P)", "(P + K * psi_log * P)"),
    ("ramp end without the rate", "ramp_end = u_model + sign * r * h", "ramp_end = u_model"),
)


def _mutant(text, repl):
    assert SOURCE.count(text) == 1, text
    src = SOURCE.replace(text, repl).replace("from .errors import GainError",
                                             "from marine_adaptive_control.core.errors import GainError")
    mod = types.ModuleType("mutant_identifier")
    mod.__dict__["__name__"] = "mutant_identifier"
    sys.modules["mutant_identifier"] = mod       # dataclasses look the module up by name
    try:
        exec(compile(src, "mutant_identifier.py", "exec"), mod.__dict__)
    finally:
        sys.modules.pop("mutant_identifier", None)
    return mod


@pytest.mark.parametrize("name,text,repl", MUTATIONS, ids=[m[0] for m in MUTATIONS])
def test_every_mutation_of_the_identifier_is_caught(name, text, repl):
    mod = _mutant(text, repl)

    def fails(check):
        try:
            check(mod)
        except AssertionError:
            return True
        return False
    assert any(fails(check) for check in CHECKS), f"mutation {name!r} passed every check"



def test_a_resumed_controller_keeps_the_identifier_variance_and_the_adaptation_time():
    """SampledController.learning_state / restore_learning (the controller node's state file): a controller
    restored from a 60 s typical ship run starts its identifier at the saved P, not the prior, and its gain decay at
    the saved t_a; bad values are refused with the reason.
    """
    from marine_adaptive_control.runs import assembly, examples
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "ship_heading.yaml").replace(duration_s=60.0)
    seen = []
    examples.run(s, sensors="typical", controller_hook=seen.append)
    saved = seen[0].learning_state()
    assert saved["adaptation_time_s"] > 30.0 and 0.0 < saved["log_T_variance"][0] < 0.01, saved

    real = assembly.estimator_config(s.vehicle, s.mode, "typical")
    c = assembly.make_controller(s, config=real)
    c.restore_learning(saved)
    assert c.adaptation_time == saved["adaptation_time_s"]
    c.step(np.zeros(1), np.zeros(1), None, np.zeros(1), np.zeros(1))
    assert c.identifier_state.P[0] == saved["log_T_variance"][0]
    fresh = assembly.make_controller(s, config=real)
    fresh.step(np.zeros(1), np.zeros(1), None, np.zeros(1), np.zeros(1))
    assert fresh.identifier_state.P[0] == 1.0                     # the prior without a saved state
    for bad in ({"adaptation_time_s": -1.0}, {"log_T_variance": [0.0]}, {"log_T_variance": [1e-3, 1e-3]}):
        with pytest.raises(GainError):
            c.restore_learning(bad)


def test_the_feedback_sigma_setting_gives_the_identifier_its_noise_variance():
    """``adaptation.actuator_feedback_sigma`` (0: the profile's σ) sets R = σ²/2 for the ship's 20 Hz rudder
    feedback read at 10 Hz; with `ideal` sensors there is no identifier; a negative σ is refused by the settings.
    """
    import dataclasses

    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import SettingsError, config_dir, from_mapping, load_yaml, to_mapping

    s = load_yaml(config_dir() / "ship_heading.yaml").replace(duration_s=0.5)
    for sigma, R in ((0.0, 0.002 ** 2 / 2), (0.004, 0.004 ** 2 / 2)):
        seen = []
        run = s.replace(adaptation=dataclasses.replace(s.adaptation, actuator_feedback_sigma=sigma))
        examples.run(run, sensors="typical", controller_hook=seen.append)
        assert seen[0].time_constant_identifier.noise_variance == pytest.approx(R, rel=1e-12)
    seen = []
    examples.run(s, sensors="ideal", controller_hook=seen.append)
    assert all(c.time_constant_identifier is None for c in seen)
    data = to_mapping(s)
    data["adaptation"]["actuator_feedback_sigma"] = -0.1
    with pytest.raises(SettingsError, match="actuator_feedback_sigma"):
        from_mapping(data)
