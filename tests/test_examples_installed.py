"""Every script in examples/ runs outside the source checkout, with infocontrol and domains as
installed packages (issue 22, item 7), or stops at once, before any work, saying what it needs.

Each script is copied alone into a temporary directory and run from there by this
environment's Python with no PYTHONPATH, so that only the installed packages are importable:
not the checkout's examples/, paper/ or tests/. Only the first step runs (``--help``, the first
check), which keeps the module to seconds.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p.name for p in (ROOT / "examples").glob("*.py"))  # a new one is tested too
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _run(args, cwd, timeout=120):
    return subprocess.run([sys.executable, *args], cwd=cwd, env=ENV, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A directory outside the checkout where infocontrol and domains import as installed."""
    where = tmp_path_factory.mktemp("elsewhere")
    probe = _run(["-c", "import infocontrol, domains, sys; print(infocontrol.__file__); "
                        "print(sys.path)"], where)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip("infocontrol is not installed in this environment (pip install -e .)")
    assert str(ROOT / "examples") not in probe.stdout  # the scripts' siblings are not at hand
    return where


def _alone(installed: Path, name: str) -> Path:
    """A directory holding a copy of examples/<name> and nothing else."""
    d = installed / name.removesuffix(".py")
    d.mkdir(exist_ok=True)
    shutil.copy(ROOT / "examples" / name, d / name)
    return d


@pytest.mark.parametrize("name", SCRIPTS)
def test_each_example_shows_its_help_outside_a_checkout(installed, name):
    d = _alone(installed, name)
    res = _run([name, "--help"], d)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("usage:") and "Traceback" not in res.stderr


def test_reproduce_table1_without_draw_domain_stops_before_any_unit(installed):
    d = _alone(installed, "reproduce_table1.py")
    out = d / "out"
    res = _run(["reproduce_table1.py", "--scale", "smoke", "--jobs", "1", "--no-progress",
                "--out", str(out)], d)  # fmt: skip
    assert res.returncode == 1
    assert "needs draw_domain.py beside it" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()  # no unit ran, no file was made
    # With draw_domain.py beside it, the check passes.
    shutil.copy(ROOT / "examples" / "draw_domain.py", d / "draw_domain.py")
    code = "import reproduce_table1 as rt; rt._require_draw_domain(); print('found')"
    res = _run(["-c", code], d)
    assert res.returncode == 0 and res.stdout.strip() == "found", res.stderr


def test_validation_study_without_its_protocol_says_what_it_needs(installed):
    d = _alone(installed, "validation_study.py")
    out = d / "out"
    res = _run(["validation_study.py", "--scale", "smoke", "--out", str(out)], d)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    err = res.stderr.strip().splitlines()[-1]
    assert "protocol.json not found" in err and "--protocol PATH" in err
    assert not out.exists()
    # Given the protocol, it parses (and the domains are that protocol's).
    protocol = d / "protocol.json"
    shutil.copy(ROOT / "paper" / "study" / "protocol.json", protocol)
    code = (
        "import validation_study as vs; "
        f"scale, s = vs.parse_args(['--protocol', {str(protocol)!r}, '--domains', 'gridworld']); "
        "print(scale, s.protocol, s.domains)"
    )
    res = _run(["-c", code], d)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["quick", str(protocol), "('gridworld',)"]
    assert json.loads(protocol.read_text())["domains"]["gridworld"]


def test_knn_regimes_forms_part_outside_a_checkout_stops_before_any_part(installed):
    d = _alone(installed, "knn_regimes.py")
    res = _run(["knn_regimes.py", "--part", "all", "--quick"], d)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "needs tests/naive.py" in res.stderr.strip().splitlines()[-1]
    assert res.stdout == ""  # the errors and ranking parts did not start


def test_mountain_car_quick_figure_goes_under_the_current_directory(installed):
    d = _alone(installed, "mountain_car.py")
    res = _run(["-c", "import mountain_car as mc; print(mc.QUICK_OUT)"], d)
    assert res.returncode == 0, res.stderr
    assert Path(res.stdout.strip()) == d.resolve() / "results" / "mountain_car_quick.png"
