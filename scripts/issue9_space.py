"""What the issue-9 scripts share (figure_gain_decay.py, figure_raw_feedback.py, ablate_ship_noise.py):
issue 9's campaign space as docs/quality.md's command gives it, its held-out stream's definition, and
the PNG writing of the figures. Not a script itself.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: issue 9's campaign space, `typical` sensors, held-out seed 7 (docs/quality.md)
ISSUE9_ARGS = ["--true-range", "0.5:2", "T=0.1s:3s", "--initial-range", "0.25:4", "--set", "adaptation.T_min=[0.02]",
               "adaptation.T_max=[15]", "--sensors", "typical", "--seed", "7"]


def held_out_definition(example: str, runs: int, duration: float, seed: int = 7) -> dict:
    """The campaign definition of issue 9's held-out stream (``campaign_space.run_settings`` draws its runs);
    ``seed`` 0 gives the tuning stream instead.
    """
    from marine_adaptive_control.cli.campaign import build_parser, resolve

    args = build_parser().parse_args(["--example", example, "--runs", str(runs), "--duration", str(duration),
                                      "--out", "unused", *ISSUE9_ARGS, "--seed", str(seed)])
    return resolve(args)[0]


def save_figure(fig, out) -> None:
    """Lay out ``fig``, write it to ``out`` (PNG, parent folders made) and print the path."""
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(out)


def section9_law(c) -> None:
    """Controller hook: docs/quality.md §9's law — T̂ by (22)/(36), not §10's actuator identifier, and the
    position-mode gain decay of §7–§9 (from t_a = 60 s) — so the figures of §7–§9 show what those sections measured.
    """
    from marine_adaptive_control import assembly
    c.time_constant_identifier = None
    c.saturation_error_model = c.law.vehicle.n == 1 and c.law.vehicle.p == 1   # §9's, with (22)/(36)
    if c.law.mode == "position":
        c.gain_decay = assembly.SECTION_9_POSITION_DECAY
