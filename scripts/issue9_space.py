"""What the wide-space scripts share (figure_gain_decay.py, figure_raw_feedback.py, ablate_ship_noise.py):
the wide campaign space as docs/notes/campaign-targets.md's command gives it, its held-out stream's definition, and
the PNG writing of the figures. Not a script itself.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: the wide campaign space, `typical` sensors, held-out seed 7 (docs/notes/campaign-targets.md)
ISSUE9_ARGS = ["--true-range", "0.5:2", "T=0.1s:3s", "--initial-range", "0.25:4", "--set", "adaptation.T_min=[0.02]",
               "adaptation.T_max=[15]", "--sensors", "typical", "--seed", "7"]


def held_out_definition(example: str, runs: int, duration: float, seed: int = 7) -> dict:
    """The campaign definition of the wide campaign space's held-out stream (``campaign_space.run_settings`` draws its
    runs); ``seed`` 0 gives the tuning stream instead.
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
    """Controller hook: the law of docs/notes/campaign-targets.md, "A second held-out stream" — T̂ by (22)/(36), not the
    actuator identifier, and the position-mode gain decay of "Fast rudders" to "A second held-out stream" (from t_a = 60
    s) — so the figures show what those sections measured.
    """
    from marine_adaptive_control import assembly
    c.time_constant_identifier = None
    c.saturation_error_model = c.law.vehicle.n == 1 and c.law.vehicle.p == 1   # the saturation error model of
                                                                               # docs/notes/campaign-targets.md, "A
                                                                               # second held-out stream", with (22)/(36)
    if c.law.mode == "position":
        c.gain_decay = assembly.SECTION_9_POSITION_DECAY
