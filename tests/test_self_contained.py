"""The repository makes sense to someone who has only the repository: no
tracked file and no report that ``prr-dyn reproduce`` writes points to the
history of its making (issue numbers) or to notes outside the repository;
and every section of the repository's own docs that the code cites exists."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve()

#: References that only make sense with the project's history or with files
#: outside the repository. The issue-number part is case-insensitive
#: ("Issue 4" too).
FORBIDDEN = re.compile(r"(?i:issues? [0-9]|issue_[0-9])|THESIS_NOTES|ARCHITECTURE §|\.\./shared")

#: Folders never part of the repository's content when git is not available.
NOT_CONTENT = {".git", ".venv", "runs", "build", "dist", "__pycache__", ".pytest_cache",
               ".hypothesis", "out"}


def tracked_files() -> list[Path]:
    """``git ls-files``; without git (e.g. an unpacked source archive) every
    file under the repository root outside build, cache and run folders."""
    try:
        r = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, timeout=30)
        if r.returncode == 0 and r.stdout:
            return [ROOT / p for p in r.stdout.decode().split("\0") if p]
    except (OSError, subprocess.SubprocessError):
        pass
    return [p for p in ROOT.rglob("*") if p.is_file()
            and not NOT_CONTENT.intersection(p.relative_to(ROOT).parts)
            and not any(part.endswith(".egg-info") for part in p.parts)]


def text_of(path: Path) -> str | None:
    """The file's text, or None for a binary file (a NUL byte or not UTF-8)."""
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def matches(text: str) -> list[str]:
    """Each forbidden reference with its line, ``"<line no>: <line>"``."""
    return [f"{text.count(chr(10), 0, m.start()) + 1}: "
            f"{text.splitlines()[text.count(chr(10), 0, m.start())].strip()[:120]}"
            for m in FORBIDDEN.finditer(text)]


@pytest.mark.parametrize("sample", ["see issue 6's notes", "(Issue 4, item 3)", "ISSUES 10-12",
                                    "issue_5.txt", "THESIS_NOTES item 5", "ARCHITECTURE §6",
                                    "../shared/THESIS_NOTES.md"])
def test_pattern_catches_the_old_references(sample):
    assert FORBIDDEN.search(sample)


@pytest.mark.parametrize("sample", ["Pinocchio issue #2759", "the issues of a planar loop",
                                    "docs/departures.md §6", "docs/architecture.md"])
def test_pattern_leaves_ordinary_text_alone(sample):
    assert not FORBIDDEN.search(sample)


def test_no_tracked_file_points_outside_the_repository():
    files = tracked_files()
    assert len(files) > 50                       # the repository was found, not an empty list
    found = {}
    for path in files:
        if path.resolve() == THIS or not path.is_file():
            continue
        text = text_of(path)
        if text is not None and (hits := matches(text)):
            found[str(path.relative_to(ROOT))] = hits
    assert not found, found


def _doc_headings(path: Path) -> set[str]:
    return {line.lstrip("#").strip() for line in path.read_text().splitlines() if line.startswith("#")}


def test_every_cited_docs_section_exists():
    """``docs/departures.md §N`` needs a heading starting "§N"; a quoted
    heading after ``docs/<page>.md,`` must be a heading of that page."""
    headings = {name: _doc_headings(ROOT / "docs" / name) for name in ("architecture.md", "departures.md")}
    cited = re.compile(r'docs/(architecture|departures)\.md(?:,? *\(?(?:§(\d+)(?:-§(\d+))?|"([^"]{1,80})"))?')
    missing, n = [], 0
    for path in tracked_files():
        text = text_of(path) if path.is_file() and path.resolve() != THIS else None
        if text is None:
            continue
        # a citation may be broken over two lines (docstrings, markdown)
        for m in cited.finditer(re.sub(r"\s*\n\s*(?:#:?\s*)?", " ", text)):
            n += 1
            page = f"{m.group(1)}.md"
            if m.group(2):
                for k in range(int(m.group(2)), int(m.group(3) or m.group(2)) + 1):
                    if not any(h.startswith(f"§{k} ") for h in headings[page]):
                        missing.append(f"{path.relative_to(ROOT)}: {page} §{k}")
            elif m.group(4) and m.group(4) not in headings[page]:
                missing.append(f"{path.relative_to(ROOT)}: {page} \"{m.group(4)}\"")
    assert n > 20                                # the citations were found
    assert not missing, missing


def test_reproduce_report_points_nowhere_outside(tmp_path, capsys):
    """The report (and every run summary) that ``prr-dyn reproduce`` writes,
    from the real report code path on short runs (``--quick``: 0.1 s runs and
    the whole ch6-step, no figures; the full report takes tens of seconds). Its
    progress is on; stderr is not a terminal here, so it writes plain progress
    lines and nothing else (no bar, no carriage return)."""
    from prr_dyn.progress import PREFIX
    from prr_dyn.thesis import beyond, reproduce
    res = reproduce.reproduce(tmp_path, progress=True, quick=True)
    err = capsys.readouterr().err
    assert "\r" not in err and all(line.startswith(PREFIX) for line in err.splitlines()), err
    report = Path(res["report"]).read_text()
    for heading in ("Table 4.2", "Table 4.3", "Table 5.2", "Table 5.4", "Table 5.5", "Table 5.6",
                    "persistently exciting", "ch. 6: convex synchronized control",
                    "qualitative claims", "Quick run", "Beyond the thesis"):
        assert heading in report, heading            # every section was written
    summaries = sorted((tmp_path / "json").glob("*.json"))
    # one summary per run, but the beyond-the-thesis comparisons (matched
    # plant, no armature), which report in the text only
    assert len(summaries) == reproduce.N_RUNS - (beyond.N_RUNS - len(beyond.CONTROLLERS))
    found = {p.name: matches(p.read_text()) for p in [Path(res["report"]), *summaries]}
    assert not any(found.values()), {k: v for k, v in found.items() if v}
