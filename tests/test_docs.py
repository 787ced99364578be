"""The documentation's examples, run as written: every fenced Python and shell block of
``README.md`` and ``docs/*.md``, extracted and evaluated by Sybil (its Markdown code-block
parsers; Python blocks through its Python evaluator, shell blocks through ``bash``).

A block is marked by an HTML comment on the line just before its fence (invisible where the
Markdown is rendered):

- no comment: the block runs in the default suite (it must be quick);
- ``<!-- docs: slow -->``: it runs with ``pytest -m slow`` (simulations, minutes);
- ``<!-- docs: illustrative: REASON -->``: it is not run and the test reports the reason (a
  cluster, hours of runs, a package install, your own code such as ``my_simulator_step``).

Every block runs verbatim in a copy of the repository as a newcomer has it: the tracked files
in a fresh git repository in a temporary folder, with ``.venv/bin/aidm``, ``.venv/bin/python``
and bare ``aidm`` / ``python`` pointing at this interpreter (the folder ``.venv`` is ignored).
Python blocks run in a namespace of their own (each is complete, so it can be copied alone),
with that folder as the working directory; shell blocks run there with ``bash -e``. After each
block ``git status --porcelain`` must be empty: an example changes no tracked file and leaves
no unignored one (issue 27).
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from sybil import Sybil
from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL_LANGUAGES = ("bash", "sh", "shell", "console")
MARK = re.compile(r"^\s*<!--\s*docs:\s*(?P<kind>[a-z-]+)(?::\s*(?P<reason>.*?))?\s*-->\s*$")
KINDS = ("slow", "illustrative")


def _run_shell(example) -> None:
    """Sybil evaluator of a shell block: the whole block in one ``bash -e`` (a failing command
    fails it), in the copy of the repository (``CLONE``, set by the fixture)."""
    res = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", example.parsed], cwd=CLONE["path"], env=CLONE["env"],
                         capture_output=True, text=True, timeout=3600)
    if res.returncode != 0:
        raise AssertionError(f"shell block failed with exit code {res.returncode}:\n{example.parsed}\n"
                             f"--- stdout\n{res.stdout[-3000:]}\n--- stderr\n{res.stderr[-3000:]}")


SYBIL = Sybil(parsers=[PythonCodeBlockParser()] + [CodeBlockParser(language=lang, evaluator=_run_shell) for lang in SHELL_LANGUAGES])
CLONE: dict = {}


def _mark_of(text: str, start: int) -> tuple[str | None, str | None]:
    """The ``docs:`` marker on the line before the fence that starts at ``start``."""
    before = text[:start].rstrip("\n ").rsplit("\n", 1)[-1]
    m = MARK.match(before)
    if m is None:
        if "docs:" in before and "<!--" in before:
            raise ValueError(f"malformed docs marker {before.strip()!r}")
        return None, None
    if m.group("kind") not in KINDS:
        raise ValueError(f"unknown docs marker {m.group('kind')!r} (known: {', '.join(KINDS)})")
    if m.group("kind") == "illustrative" and not m.group("reason"):
        raise ValueError("an illustrative block needs a reason: <!-- docs: illustrative: REASON -->")
    return m.group("kind"), m.group("reason")


def _examples():
    """(document, example, marker kind, reason) of every Python and shell block, in order."""
    out = []
    for path in DOCUMENTS:
        document = SYBIL.parse(path)
        for example in document.examples():
            kind, reason = _mark_of(document.text, example.region.start)
            out.append((path, example, kind, reason))
    return out


EXAMPLES = _examples()


def _params():
    for path, example, kind, reason in EXAMPLES:
        # the id names the block's first command too, so a run can select blocks by it (.ci/run
        # leaves out the README's 19-minute reproduction with -k "not aidm-reproduce")
        first = next((l.strip() for l in str(example.parsed).splitlines() if l.strip() and not l.strip().startswith("#")), "")
        slug = re.sub(r"[^a-z0-9]+", "-", re.sub(r"^(\.venv/bin/|python -m venv .*&& )", "", first).lower()).strip("-")[:40]
        ident = f"{path.relative_to(ROOT)}:{example.line}:{slug}"
        marks = []
        if kind == "slow":
            marks = [pytest.mark.slow, pytest.mark.timeout(3600)]
        elif kind == "illustrative":
            marks = [pytest.mark.skip(reason=f"illustrative: {reason}")]
        yield pytest.param(example, id=ident, marks=marks)


def _script(path: Path, text: str) -> None:
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=docs", "-c", "user.email=docs@example.invalid", *args], cwd=cwd,
                          capture_output=True, text=True, check=True).stdout


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """The tracked files of this checkout as a fresh git repository, with its ``.venv/bin``
    (ignored) and a ``PATH`` whose ``aidm`` and ``python`` are this interpreter's."""
    if shutil.which("git") is None:
        pytest.skip("no git binary")
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip(f"{ROOT} is not a git checkout")
    tracked = listed.stdout
    dest = tmp_path_factory.mktemp("clone") / "aidm"
    for name in filter(None, tracked.split("\0")):
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    _git(dest, "init", "-q")
    _git(dest, "add", "-A")
    _git(dest, "commit", "-q", "-m", "snapshot")
    shims = dest.parent / "bin"
    for folder in (dest / ".venv" / "bin", shims):
        folder.mkdir(parents=True, exist_ok=True)
        _script(folder / "aidm", f'#!/bin/sh\nexec "{sys.executable}" -m aidm.cli "$@"\n')
        _script(folder / "python", f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    env = dict(os.environ, PATH=f"{shims}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONPATH=str(dest / "src"))
    CLONE.update(path=dest, env=env)
    assert _git(dest, "status", "--porcelain") == ""
    yield dest
    CLONE.clear()


@pytest.mark.parametrize("example", list(_params()))
def test_documented_example_runs_verbatim_and_leaves_the_checkout_clean(example, clone, monkeypatch):
    monkeypatch.chdir(clone)
    example.namespace.clear()  # each block is complete on its own
    try:
        example.evaluate()
    finally:
        dirty = _git(clone, "status", "--porcelain")
        if dirty:  # put the copy back for the blocks after this one
            _git(clone, "checkout", "-q", "--", ".")
            _git(clone, "clean", "-fdq")
    assert dirty == "", f"the example changed or left files outside the ignored folders:\n{dirty}"


def test_every_python_and_shell_block_is_collected_and_marked_well():
    fences = 0
    for path in DOCUMENTS:
        text = path.read_text(encoding="utf-8")
        fences += len(re.findall(r"^[ \t>]*```(?:python|py|python3|" + "|".join(SHELL_LANGUAGES) + r")\b", text, re.MULTILINE))
    assert len(EXAMPLES) == fences  # no Python or shell block escapes the test
    kinds = {kind for *_, kind, _ in EXAMPLES}
    assert None in kinds and "slow" in kinds and "illustrative" in kinds
    with pytest.raises(ValueError, match="unknown docs marker"):
        _mark_of("<!-- docs: slwo -->\n```bash\n", len("<!-- docs: slwo -->\n"))
    with pytest.raises(ValueError, match="needs a reason"):
        _mark_of("<!-- docs: illustrative -->\n```bash\n", len("<!-- docs: illustrative -->\n"))
    assert _mark_of("text\n<!-- docs: illustrative: a cluster -->\n\n```bash\n", 43) == ("illustrative", "a cluster")


def test_shipped_spec_lists_in_the_docs_match_the_package():
    from aidm.experiments.spec import shipped_specs

    shipped = set(shipped_specs())
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"`run`, `query`, `report` and `reproduce` are the experiment layer: specifications as data\s*\(([^)]*) are shipped", readme)
    assert m, "README: the sentence that lists the shipped specifications"
    assert set(re.findall(r"`([a-z0-9-]+)`", m.group(1))) == shipped
    experiments = (ROOT / "docs" / "experiments.md").read_text(encoding="utf-8")
    table = re.search(r"<!-- shipped-specs -->(.*?)<!-- /shipped-specs -->", experiments, re.S)
    assert table, "docs/experiments.md: the table of shipped specifications between <!-- shipped-specs --> markers"
    assert set(re.findall(r"^\|\s*`([a-z0-9-]+)`", table.group(1), re.MULTILINE)) == shipped
