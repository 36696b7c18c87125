"""Style check: ``ruff check`` over the whole repository passes with the repository's ``ruff.toml``.

Runs the ruff of the interpreter running the tests (``python -m ruff``; ruff is a pinned test
dependency in requirements.txt), from the repository root so ruff finds ``ruff.toml`` and its
excludes (``build``, ``install``, ``log``, ``out``, ``.venv``). Skipped only when ruff is not
importable. ``--no-cache`` keeps the run from writing ``.ruff_cache`` into the source tree.
"""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

REPO_ROOT = Path(__file__).resolve().parent.parent
RUFF_TIMEOUT_S = 120.0


def test_ruff_check_passes_on_the_repository():
    pytest.importorskip("ruff", reason="ruff is not installed for this interpreter (pip install ruff)")
    assert (REPO_ROOT / "ruff.toml").is_file(), f"no ruff.toml at the repository root {REPO_ROOT}"
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                       cwd=REPO_ROOT, capture_output=True, text=True, timeout=RUFF_TIMEOUT_S)
    assert r.returncode == 0, f"ruff check found problems (exit code {r.returncode}):\n{r.stdout}{r.stderr}"
