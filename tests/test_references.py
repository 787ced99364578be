"""Every path a tracked file cites exists in the repository.

Scans the text of every file ``git ls-files`` lists for repository paths (``docs/…``,
``src/…``, ``scripts/…``, ``tests/…``, ``benchmarks/…``, ``examples/…``), for the
specification's paths (``spec/…``, ``../shared/…``, the spec's file names), which are not
part of the repository, and for section citations of that specification (``spec §4``,
``experiments §6.1``, ``open items §1.2``). A path is resolved against the repository root
and, for relative links, against the citing file's folder. URLs never match (the path must not
follow a ``/``), nor do paths at a commit (``git show 93715a3:scripts/x.py`` names a file in
the repository's history) or the package's own data paths (``aidm/data/…``).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Repository folders whose paths are checked, and the specification's folders (never in it).
REPO_PREFIXES = ("docs", "src", "scripts", "tests", "benchmarks", "examples")
PATH = re.compile(r"(?<![\w./:-])((?:\.\./)*(?:spec|shared|src/aidm|" + "|".join(p for p in REPO_PREFIXES if p != "src")
                  + r")/[\w./*-]*[\w*])")
#: The specification's own file names (outside the repository), cited without a folder.
SPEC_FILES = re.compile(r"(?<![\w/.-])(model_open_items\.md|source_data_scenarios\.md|decisions\.md)")
#: Section citations of the specification without a path ("experiments §6.1", "spec §4.4").
SPEC_SECTIONS = re.compile(r"\b(spec|experiments|open items) §")

#: (file, cited path) pairs that stay, with the reason.
ALLOWED = {
    # A verbatim copy of the human-data README beside the checkout (tests/test_human_data.py
    # checks that the shipped copy equals it byte for byte), so its provenance line stays.
    ("src/aidm/data/human/README.md", "../../spec/experiments.md"),
    # The optional comparison with that data beside the checkout (skipped where it is absent).
    ("tests/test_human_data.py", "../shared/data/human"),
}


def tracked_text_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout (the scan needs git ls-files)")
    return [p for p in out.decode().split("\0") if p and p != "tests/test_references.py"]


def read_text(rel: str) -> str | None:
    path = ROOT / rel
    if not path.is_file() or path.stat().st_size > 2_000_000:
        return None
    data = path.read_bytes()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def resolves(rel_file: str, cited: str) -> bool:
    if cited.startswith(("spec/", "shared/")) or cited.startswith("../"):
        # the specification and anything beside the checkout are outside the repository; a
        # relative link is fine only if it lands inside it
        target = (ROOT / rel_file).parent / cited
        inside = target.resolve().is_relative_to(ROOT)
        return inside and target.exists() and not cited.startswith(("spec/", "shared/"))
    if "*" in cited:  # a glob, e.g. tests/test_mechanisms_*.py
        return any(ROOT.glob(cited))
    return (ROOT / cited).exists() or ((ROOT / rel_file).parent / cited).exists()


def offenders() -> list[str]:
    found = []
    for rel in tracked_text_files():
        text = read_text(rel)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for m in PATH.finditer(line):
                cited = m.group(1).rstrip(".")
                if (rel, cited) not in ALLOWED and not resolves(rel, cited):
                    found.append(f"{rel}:{n}: {cited}")
            for m in SPEC_FILES.finditer(line):
                if (rel, m.group(1)) not in ALLOWED:
                    found.append(f"{rel}:{n}: {m.group(1)} (a file of the specification, not in the repository)")
            for m in SPEC_SECTIONS.finditer(line):
                found.append(f"{rel}:{n}: '{m.group(0)}' (a section of the specification, not in the repository)")
    return found


def test_every_cited_path_is_in_the_repository():
    bad = offenders()
    assert not bad, (f"{len(bad)} reference(s) to paths that are not in the repository (cite docs/model.md, "
                     "docs/scenarios.md, docs/experiments.md, the paper's sections or the Source Data instead):\n  "
                     + "\n  ".join(bad))


def test_the_scan_finds_what_it_should():
    assert PATH.findall("see spec/model.md §4 and docs/model.md") == ["spec/model.md", "docs/model.md"]
    assert PATH.findall("https://example.org/docs/x.md, git show abc1234:scripts/old.py, aidm/data/human") == []
    assert PATH.findall("`../shared/data/human`") == ["../shared/data/human"]
    assert PATH.findall("every src/href is inline; tests/test_mechanisms_*.py") == ["tests/test_mechanisms_*.py"]
    assert resolves("tests/conftest.py", "tests/test_mechanisms_*.py")
    assert not resolves("README.md", "spec/model.md") and not resolves("tests/x.py", "../shared/data/human")
    assert resolves("README.md", "docs/model.md") and resolves("docs/model_choices.md", "docs/model.md")
    assert SPEC_FILES.findall("source_data_scenarios.md §2 and docs/history/open_decisions.md") == ["source_data_scenarios.md"]
    assert SPEC_SECTIONS.findall("experiments §9, docs/model.md §3.2") == ["experiments"]
