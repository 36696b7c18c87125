"""Names say what things are, and docs are cited by file and section title.

* No issue numbers (``issue 9``, ``issue9``, ``Issue-12``) or section numbers (``§7``) in the package,
  the simulator, the tests, scripts and benchmarks, the README, or the guides, theory and reference docs
  (the dated engineering notes in docs/notes/ may cite anything; this file names the patterns, so it is
  not scanned).
* Every ``docs/…`` path cited there (and in the notes) names a file that exists, and every section cited by title
  (``docs/notes/campaign-targets.md, "Runs on a bound"``) is the start of a heading of that file.
"""

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ["marine_adaptive_control", "marine_sim", "marine_vehicle_data", "test", "scripts", "bench", "config",
           "launch", "README.md", "docs/README.md", "docs/guides", "docs/theory", "docs/reference"]
SUFFIXES = {".py", ".md", ".yaml", ".yml", ".sh", ".cfg", ".toml"}
HISTORY = re.compile(r"issue[ _-]?\d|§\s?\d|\bsection_?\d", re.IGNORECASE)   # "Section 3.2" (the paper's) is fine

def _files(parts=tuple(SCANNED)):
    for part in parts:
        base = ROOT / part
        paths = [base] if base.is_file() else sorted(base.rglob("*")) if base.is_dir() else []
        for p in paths:
            if p.is_file() and p.suffix in SUFFIXES and "__pycache__" not in p.parts and p != Path(__file__):
                yield p


def test_no_issue_or_section_numbers_in_code_tests_and_user_docs():
    found = []
    for p in _files():
        rel = p.relative_to(ROOT).as_posix()
        for name in [rel] + p.read_text(encoding="utf-8").splitlines():
            if HISTORY.search(name):
                found.append(f"{rel}: {name.strip()[:140]}")
    assert not found, ("issue or section numbers (name the concept; cite a doc by its file and section title):\n"
                       + "\n".join(found))


def _headings(path):
    return [re.sub(r"^#+\s*", "", line).strip() for line in path.read_text(encoding="utf-8").splitlines()
            if line.startswith("#")]


def test_cited_docs_and_section_titles_exist():
    cite = re.compile(r"(docs/[\w./-]+\.md)(?:,?\s+[\"']([^\"']+)[\"'](?:(?:\s+and\s+|\s+to\s+)[\"']([^\"']+)[\"'])?)?")
    missing = []
    for p in _files(tuple(SCANNED) + ("docs/notes",)):      # the notes' citations too
        rel = p.relative_to(ROOT).as_posix()
        # comments and docstrings wrap: join the lines (and their comment markers) before matching
        text = re.sub(r"\s*\n\s*(?:#:?\s)?", " ", p.read_text(encoding="utf-8"))
        for m in cite.finditer(text):
            doc = ROOT / m.group(1)
            if not doc.is_file():
                missing.append(f"{rel}: {m.group(1)} does not exist")
                continue
            heads = _headings(doc)
            for title in filter(None, m.groups()[1:]):
                if not any(h.startswith(title) for h in heads):
                    missing.append(f'{rel}: {m.group(1)} has no section "{title}"')
    assert not missing, "\n".join(missing)


def test_cited_test_files_exist():
    """Every ``test/test_*.py`` the README and the user docs cite (the README's guarantees table links its proof)
    names a test file that exists.
    """
    cite = re.compile(r"\btest/(test_\w+\.py)")
    missing = []
    for p in _files(("README.md", "docs/README.md", "docs/guides", "docs/theory")):
        for m in cite.finditer(p.read_text(encoding="utf-8")):
            if not (ROOT / "test" / m.group(1)).is_file():
                missing.append(f"{p.relative_to(ROOT).as_posix()}: test/{m.group(1)} does not exist")
    assert not missing, "\n".join(sorted(set(missing)))


def test_the_readme_guarantees_table_covers_every_entry_point_with_its_proof():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Guarantees on bad input", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `") or line.startswith("| nodes")]
    entry = {line.split("|")[1].strip().strip("`"): line for line in rows}
    assert set(entry) == {"reproduce", "campaign", "tune", "identify", "recover", "replay", "nodes"}, sorted(entry)
    for name, line in entry.items():
        proofs = re.findall(r"\]\(test/(test_\w+\.py)\)", line.split("|")[3])
        assert proofs, f"{name}: no test file linked"
        assert all((ROOT / "test" / f).is_file() for f in proofs), (name, proofs)
    assert len(section.strip().splitlines()) <= 15 and len(text.splitlines()) <= 200
