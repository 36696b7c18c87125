"""What the real-sensor figure and ablation scripts share (figure_*.py, ablate_ship_noise.py): the `typical`
campaign space of docs/notes/campaign-targets.md (its command), its held-out stream's definition, the
estimator of the gradient T̂ law the older figures show, and the PNG writing of the figures. Not a script itself.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: the `typical` campaign space, held-out seed 7 (docs/notes/campaign-targets.md)
TYPICAL_CAMPAIGN_ARGS = ["--true-range", "0.5:2", "T=0.1s:3s", "--initial-range", "0.25:4", "--set",
                         "adaptation.T_min=[0.02]", "adaptation.T_max=[15]", "--sensors", "typical", "--seed", "7"]


def held_out_definition(example: str, runs: int, duration: float, seed: int = 7) -> dict:
    """The campaign definition of the `typical` campaign's held-out stream (``campaign_space.run_settings`` draws
    its runs); ``seed`` 0 gives the tuning stream instead.
    """
    from marine_adaptive_control.campaigns.campaign_cluster import resolve
    from marine_adaptive_control.cli.campaign import build_parser

    args = build_parser().parse_args(["--example", example, "--runs", str(runs), "--duration", str(duration),
                                      "--out", "unused", *TYPICAL_CAMPAIGN_ARGS, "--seed", str(seed)])
    return resolve(args)[0]


def save_figure(fig, out) -> None:
    """Lay out ``fig``, write it to ``out`` (PNG, parent folders made) and print the path."""
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(out)


def gradient_law(mode: str):
    """Estimator change for :func:`marine_adaptive_control.runs.assembly.run` (``estimator=``): the gradient T̂ law —
    T̂ by (22)/(36) with the saturation error model, not the actuator identifier, and the position-mode gain decay
    from t_a = 60 s (``core.estimator_config.gradient_time_constant_law``) — so the figures made before the
    identifier show what was measured then.
    """
    from marine_adaptive_control.core.estimator_config import gradient_time_constant_law

    return lambda c: gradient_time_constant_law(c, mode)
