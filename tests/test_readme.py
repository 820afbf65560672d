"""The READMEs and the user guide say only what works: every snippet runs, every command parses.

A newcomer copies from README.md, paper/README.md and the documentation's pages (docs/**/*.md,
the user guide) after ``make reproduce``. Each ```python block runs as written in a fresh
interpreter (from an empty working directory, with only the installed package), and each
``.venv/bin/python SCRIPT ARGS`` command is run (in this process) with ``--help`` appended:
argparse reads the arguments in order, so the command exits 2 on any argument it does not accept
before it reaches ``--help``, and 0 without doing any work. (The gallery's examples, docs/gallery/,
run when ``make docs`` builds the site.)
"""

from __future__ import annotations

import os
import re
import runpy
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The user guide's pages, not what the build generates (docs/_build, the API pages).
_GENERATED = ("_build", "api", "generated_gallery")
GUIDE = sorted(
    p for p in (ROOT / "docs").rglob("*.md")
    if p.relative_to(ROOT / "docs").parts[0] not in _GENERATED
)
DOCS = [ROOT / "README.md", ROOT / "paper" / "README.md", *GUIDE]
COMMAND = re.compile(r"\.venv/bin/python (?!-)[^`\n#]+")


def _blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.M | re.S)


def _snippets() -> list:
    out = []
    for doc in DOCS:
        for i, code in enumerate(_blocks(doc.read_text(), "python")):
            out.append(pytest.param(code, id=f"{doc.relative_to(ROOT)}-python-{i}"))
    return out


def _commands() -> list:
    seen, out = set(), []
    for doc in DOCS:
        for match in COMMAND.finditer(doc.read_text()):
            command = match.group(0).strip()
            if command not in seen:
                seen.add(command)
                out.append(pytest.param(command, id=command.removeprefix(".venv/bin/python ")))
    return out


def _environment() -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    env.pop("PYTHONSTARTUP", None)
    return env


def test_the_readmes_have_snippets_and_commands():
    # The extraction itself must find what the READMEs show, or the tests below check nothing.
    assert len(_snippets()) >= 5
    assert len(_commands()) >= 10


def test_the_user_guide_is_checked_too():
    # The guide's pages are found, and their snippets and commands are among those checked.
    names = {p.relative_to(ROOT).as_posix() for p in GUIDE}
    assert {"docs/guide/own_environment.md", "docs/guide/studies.md"} <= names
    ids = [param.id for param in _snippets()]
    assert sum(i.startswith("docs/guide/") for i in ids) >= 5, ids
    guide_text = "".join(p.read_text() for p in GUIDE)
    assert any(str(param.values[0]) in guide_text for param in _commands())


@pytest.mark.slow
@pytest.mark.parametrize("code", _snippets())
def test_snippet_runs_as_written(code, tmp_path):
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=_environment(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.mark.parametrize("command", _commands())
def test_command_arguments_parse(command, monkeypatch, capsys):
    words = shlex.split(command)
    script = ROOT / words[1]
    assert script.is_file(), f"{words[1]} does not exist"
    # In this process (the scripts' imports are already loaded): argparse exits before any work.
    monkeypatch.setattr(sys, "argv", [str(script), *words[2:], "--help"])
    monkeypatch.setattr(sys, "path", [str(script.parent), *sys.path])
    monkeypatch.chdir(ROOT)
    with pytest.raises(SystemExit) as exit_:
        runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr()
    assert exit_.value.code in (0, None), out.err[-2000:]
    assert "usage:" in out.out


LINK = re.compile(r"\]\(([^)\s]+)\)")  # markdown links and images: [text](target)
INCLUDE = re.compile(r"^```\{include\} (\S+)", flags=re.M)  # MyST includes in the guide


def test_the_readme_is_a_doorway():
    # The README is short and points into the documentation, which holds the rest.
    text = (ROOT / "README.md").read_text()
    assert len(text) <= 12_000, len(text)
    targets = set(LINK.findall(text))
    assert {"docs/guide/own_environment.md", "docs/guide/validation_study.md"} <= targets


# The folder beside the repository that a user does not have, spelled in two parts so that
# this file does not match itself.
OUTSIDE = "shared" + "/"

@pytest.mark.parametrize("doc", [ROOT / "README.md", *GUIDE], ids=lambda p: p.name)
def test_links_stay_inside_the_repository(doc):
    # Every relative link, image and include names a file of this repository, none outside it.
    text = doc.read_text()
    assert OUTSIDE not in text
    for target in LINK.findall(text) + INCLUDE.findall(text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue  # a web address or an anchor of the same page
        path = (doc.parent / target.split("#")[0]).resolve()
        assert path.is_relative_to(ROOT), f"{doc.name}: {target} is outside the repository"
        assert path.exists(), f"{doc.name}: {target} does not exist"


def test_no_tracked_file_points_outside_the_repository():
    # A user has only the repository: the domain's specification is docs/guide/mediated.md.
    import subprocess

    try:
        files = subprocess.run(["git", "ls-files", "*.md", "*.py", "*.rst", "*.toml"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    hits = [f for f in files if OUTSIDE in (ROOT / f).read_text(errors="replace")]
    assert hits == []
