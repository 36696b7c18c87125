#!/usr/bin/env python3
"""Mutation check of the control laws: every listed mutation of core/laws.py must fail a law test.

Each mutation is one textual change of ``marine_adaptive_control/core/laws.py`` (a flipped sign, a dropped
term). For each, the package is copied to a temporary directory, the change applied, and the law tests
(``test/test_law_identities.py``, the pointwise Lyapunov identities, by default) run against the copy in
a forked child process. A mutation is *caught* when a test fails; the script prints which test caught it
and exits non-zero if any mutation escaped (or the unmutated copy fails). From the repository root:

    python scripts/mutate_laws.py [--workers 2] [--only NAME ...] [--tests test/test_law_identities.py]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAWS = Path("marine_adaptive_control/core/laws.py")
DEFAULT_TESTS = ("test/test_law_identities.py",)
PACKAGES = ("marine_adaptive_control", "marine_sim", "marine_vehicle_data")

#: (name, exact text in laws.py, replacement). Each text must occur exactly once.
MUTATIONS = (
    ("flip Bᵀṽ in (20)", "coupling = B.T @ v_t", "coupling = -B.T @ v_t"),
    ("drop Bᵀṽ in (20)", "coupling = B.T @ v_t", "coupling = 0.0 * (B.T @ v_t)"),
    ("flip BᵀJ⁻¹s in (34)", "coupling = B.T @ Js", "coupling = -B.T @ Js"),
    ("drop BᵀJ⁻¹s in (34)", "coupling = B.T @ Js", "coupling = 0.0 * (B.T @ Js)"),
    ("drop J⁻¹ in (34)", "coupling = B.T @ Js", "coupling = B.T @ s"),
    ("drop J⁻¹ in (35)", "theta_dot = -g.Gamma @ (Phi.T @ Js)", "theta_dot = -g.Gamma @ (Phi.T @ s)"),
    ("drop J̇ᵀK_η s in u̇_d", " - J_dot.T @ Ks", ""),
    ("drop Φθ̂̇ in u̇_d (position)", "tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - J_dot.T",
     "tau_dot = Phi_dot @ theta_hat - J_dot.T"),
    ("drop Φθ̂̇ in u̇_d (velocity)", "tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - g.K",
     "tau_dot = Phi_dot @ theta_hat - g.K"),
    ("drop Φ̇θ̂ in u̇_d (velocity)", "tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - g.K",
     "tau_dot = Phi @ theta_dot - g.K"),
    ("drop K_v ṽ̇ in u̇_d", " - g.K @ v_t_dot", ""),
    ("drop JᵀK_η ṡ in u̇_d", " - J.T @ (g.K @ s_dot)", ""),
    ("flip sign of (21)", "theta_dot = -g.Gamma @ (Phi.T @ v_t)", "theta_dot = g.Gamma @ (Phi.T @ v_t)"),
    ("(21) with v instead of ṽ", "theta_dot = -g.Gamma @ (Phi.T @ v_t)", "theta_dot = -g.Gamma @ (Phi.T @ v)"),
    ("flip sign of (35)", "theta_dot = -g.Gamma @ (Phi.T @ Js)", "theta_dot = g.Gamma @ (Phi.T @ Js)"),
    ("flip sign of (22)/(36)", "T_dot = -g.alpha * u_tilde * u_d_dot", "T_dot = g.alpha * u_tilde * u_d_dot"),
    ("(22)/(36) with u_d for u̇_d", "T_dot = -g.alpha * u_tilde * u_d_dot", "T_dot = -g.alpha * u_tilde * u_d"),
    ("flip K_u ũ in (20)/(34)", "w = T_hat * u_d_dot - coupling - g.K_u @ u_tilde",
     "w = T_hat * u_d_dot - coupling + g.K_u @ u_tilde"),
    ("drop T̂u̇_d in (20)/(34)", "w = T_hat * u_d_dot - coupling - g.K_u @ u_tilde",
     "w = -coupling - g.K_u @ u_tilde"),
    ("flip K_v ṽ in (19)", "tau = Phi @ theta_hat - g.K @ v_t", "tau = Phi @ theta_hat + g.K @ v_t"),
    ("drop Jᵀ in (33)", "tau = Phi @ theta_hat - J.T @ Ks", "tau = Phi @ theta_hat - Ks"),
    ("flip λ in (29)", "eta_r_dot = eta_d_dot - lam * e", "eta_r_dot = eta_d_dot + lam * e"),
    ("drop λ in η̈_r", "eta_r_ddot = eta_d_ddot - lam * e_dot", "eta_r_ddot = eta_d_ddot"),
    ("J for J⁻¹ in (31)", "v_r = J_inv @ eta_r_dot", "v_r = J @ eta_r_dot"),
    ("drop J̇v_r in (32)", "a_r = eta_r_ddot - J_dot @ v_r", "a_r = eta_r_ddot"),
    ("drop (J⁻¹)˙ in v̈_r", "v_r_ddot = J_inv_dot @ a_r + ", "v_r_ddot = "),
    ("drop Ḃ⁺τ in u̇_d (B(v))", "u_d_dot = u_d_dot + Bp_dot @ tau", "u_d_dot = u_d_dot"),
    ("hold: drop the AB2 prediction of u_d", "ff = ff + (0.5 * h) * step", "ff = ff"),
    ("hold: drop the arc-shifted target", "u_tilde = u_tilde + lead * u_d_dot", "u_tilde = u_tilde"),
    ("hold: drop the shifted target's rate", "ff = ff - lead * step", "ff = ff"),
    ("hold: drop the reference model's correction", "corr = corr + self.reference_correction(",
     "corr = corr + 0.0 * self.reference_correction("),
    ("hold: drop the arc's mean acceleration", "return self.h * (u_d_dot2 - u_d_dot)", "return 0.0 * u_d_dot"),
    ("hold: flip the arc's mean acceleration", "v_dot2 = v_dot + np.linalg.solve(",
     "v_dot2 = v_dot - np.linalg.solve("),
    ("hold: reference correction without its lead part", "return G_miss - lead * G_rate", "return G_miss"),
    ("hold: arc lead κ = x/12 everywhere",
     "kappa = np.where(small, x / 12.0 - x ** 3 / 720.0, 0.5 / np.tanh(0.5 * xs) - 1.0 / xs)", "kappa = x / 12.0"),
    ("hold: Euler for E", "one_minus_E = -np.expm1(-h * K_u_diag / T_hat)", "one_minus_E = h * K_u_diag / T_hat"),
    ("hold: h/T̂ for 1 − e^{−h/T̂}", "return u + move / -np.expm1(-h / T_hat)", "return u + move * T_hat / h"),
    ("decay: drop γ in (21)", "theta_dot = self.adaptation_gain * theta_dot    # Γ(t) = γΓ in (21)",
     "theta_dot = theta_dot    # Γ(t) = γΓ in (21)"),
    ("decay: drop γ in (35)", "theta_dot = self.adaptation_gain * theta_dot    # Γ(t) = γΓ in (35)",
     "theta_dot = theta_dot    # Γ(t) = γΓ in (35)"),
    ("decay: drop γ in (22)/(36)", "T_dot = self.adaptation_gain * T_dot", "T_dot = T_dot"),
)


def mutated_source(text: str, old: str, new: str) -> str:
    if text.count(old) != 1:
        raise ValueError(f"mutation text must occur exactly once in {LAWS}, found {text.count(old)}: {old!r}")
    return text.replace(old, new)


def prepare(root: Path, source: str, tests) -> None:
    """A copy of the packages with ``source`` as core/laws.py, and of the test files."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, root / pkg, ignore=ignore)
    (root / LAWS).write_text(source, encoding="utf-8")
    (root / "test").mkdir()
    for t in tests:
        shutil.copy2(REPO / t, root / "test" / Path(t).name)


def _child(source: str, tests, conn) -> None:
    """In a forked child: run the law tests against a temporary copy whose core/laws.py is ``source``."""
    import contextlib
    import io

    import pytest
    tmp = tempfile.mkdtemp(prefix="mutant_")
    try:
        prepare(Path(tmp), source, tests)
        for mod in [m for m in sys.modules if m.split(".")[0] in PACKAGES or m.startswith("test_")]:
            del sys.modules[mod]
        sys.path.insert(0, tmp)
        os.chdir(tmp)
        import marine_adaptive_control.core.laws as laws
        if not laws.__file__.startswith(tmp):
            raise RuntimeError(f"the mutated copy is not the one imported ({laws.__file__})")
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            rc = pytest.main(["-x", "-q", "-rf", "-p", "no:cacheprovider", *("test/" + Path(t).name for t in tests)])
        out = buf.getvalue()
        m = re.search(r"^FAILED (\S+)", out, re.M)
        conn.send((int(rc) == 0, m.group(1) if m else out.strip().splitlines()[-1:]))
    except BaseException as exc:  # report, never hang the parent
        conn.send((False, f"error: {exc!r}"))
    finally:
        conn.close()
        shutil.rmtree(tmp, ignore_errors=True)


def run_all(names=None, tests=DEFAULT_TESTS, workers: int = 2) -> dict:
    """Run the baseline and the mutations; returns {"baseline": (passed, info), "mutations": [(name, caught, by)]}.

    Each run is a forked child of this process (numpy and pytest already imported), at most ``workers``
    at a time.
    """
    import multiprocessing as mp
    from multiprocessing.connection import wait

    import numpy  # noqa: F401  (imported once here, inherited by every child)
    import pytest  # noqa: F401
    text = (REPO / LAWS).read_text(encoding="utf-8")
    chosen = [m for m in MUTATIONS if names is None or m[0] in names]
    jobs = [("<baseline>", text)] + [(name, mutated_source(text, old, new)) for name, old, new in chosen]
    ctx = mp.get_context("fork")
    results, running = {}, {}
    pending = list(jobs)
    while pending or running:
        while pending and len(running) < max(1, workers):
            name, src = pending.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(src, tests, send), daemon=True)
            proc.start()
            send.close()
            running[recv] = (name, proc)
        for conn in wait(list(running)):
            name, proc = running.pop(conn)
            try:
                results[name] = conn.recv()
            except EOFError:
                results[name] = (False, f"child died (exit code {proc.exitcode})")
            proc.join()
    rows = [(name, not results[name][0], results[name][1]) for name, _ in jobs[1:]]
    return {"baseline": results["<baseline>"], "mutations": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="parallel test runs (default 2)")
    ap.add_argument("--only", nargs="*", default=None, help="run only the mutations with these names")
    ap.add_argument("--tests", nargs="*", default=list(DEFAULT_TESTS), help="test files run against each mutant")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = ap.parse_args(argv)
    if args.list:
        for name, old, new in MUTATIONS:
            print(f"{name}: {old!r} -> {new!r}")
        return 0
    res = run_all(args.only, tuple(args.tests), args.workers)
    ok, info = res["baseline"]
    print(f"unmutated laws.py: {'passes' if ok else 'FAILS: ' + str(info)}")
    width = max(len(r[0]) for r in res["mutations"]) if res["mutations"] else 10
    for name, caught, by in res["mutations"]:
        print(f"{name:<{width}}  {'caught by ' + str(by) if caught else 'ESCAPED'}")
    escaped = [r[0] for r in res["mutations"] if not r[1]]
    print(f"{len(res['mutations']) - len(escaped)}/{len(res['mutations'])} mutations caught")
    return 0 if ok and not escaped else 1


if __name__ == "__main__":
    sys.exit(main())
