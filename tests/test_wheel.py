"""The released package: the sdist and wheel that ``python -m build`` makes, installed and used.

The wheel is built the way a release is (sdist first, the wheel from the sdist), offline
(``--no-isolation``: the dev extra puts the build backend in this environment), from a copy of the
working tree so that the checkout is left alone. It is installed with ``--no-index`` into a fresh
venv whose only other path is this environment's site-packages (for the dependencies, through a
``.pth`` line, which does not run the editable install's hooks there), and used from a directory
outside the checkout, so that nothing can be imported from the source tree.
"""

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import zipfile
from fnmatch import fnmatch
from importlib.metadata import version
from pathlib import Path

import pytest
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("infocontrol", "domains")
# Written by Python and numba next to the sources; never part of a release.
BUILD_LEFTOVERS = ("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info", "build", "dist")

pytestmark = pytest.mark.slow


def _run(*args, cwd, **kw):
    out = subprocess.run(args, cwd=cwd, capture_output=True, text=True, **kw)
    assert out.returncode == 0, f"{' '.join(map(str, args))} failed:\n{out.stdout}\n{out.stderr}"
    return out


def _source_files() -> set[str]:
    """Every file of the two packages in the working tree, as paths inside a wheel."""
    files = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*"):
            parts = path.relative_to(ROOT).parts
            leftover = any(fnmatch(part, pattern) for part in parts for pattern in BUILD_LEFTOVERS)
            if path.is_file() and not leftover:
                files.add("/".join(parts))
    return files


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    backend = Version(version("setuptools"))
    if backend < Version("77"):
        pytest.fail(
            f"setuptools {backend} is installed; building offline needs setuptools>=77 "
            "(pyproject's build-system). Reinstall the dev extra: pip install -e '.[dev]'"
        )
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns(*BUILD_LEFTOVERS)
    for name in ("pyproject.toml", "README.md", "LICENSE", "MANIFEST.in", "CHANGELOG.md",
                 "CITATION.cff"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, src / name)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, src / package, ignore=ignore)
    out = tmp_path_factory.mktemp("dist")
    build = _run(sys.executable, "-m", "build", "--no-isolation", "--outdir", out, src, cwd=src)
    # setuptools' banner for a license written as a TOML table (or any other deprecation).
    assert "deprecat" not in (build.stdout + build.stderr).lower(), build.stderr
    return out


def _wheel(dist: Path) -> Path:
    (wheel,) = dist.glob("*.whl")
    return wheel


def test_build_makes_an_sdist_and_a_wheel_twine_accepts(dist):
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    stem = f"{project['name']}-{project['version']}"
    assert sorted(p.name for p in dist.iterdir()) == [f"{stem}-py3-none-any.whl", f"{stem}.tar.gz"]
    check = _run(sys.executable, "-m", "twine", "check", "--strict", *dist.iterdir(), cwd=dist)
    assert check.stdout.count("PASSED") == 2, check.stdout
    with tarfile.open(dist / f"{stem}.tar.gz") as sdist:
        names = set(sdist.getnames())
    for name in ("LICENSE", "README.md", "CHANGELOG.md", "CITATION.cff", "pyproject.toml"):
        assert f"{stem}/{name}" in names, name


def test_wheel_holds_every_file_of_the_packages_and_the_license(dist):
    names = set(zipfile.ZipFile(_wheel(dist)).namelist())
    missing = _source_files() - names
    assert not missing, f"the wheel misses {sorted(missing)}"
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    info = f"{project['name']}-{project['version']}.dist-info"
    assert f"{info}/licenses/LICENSE" in names
    metadata = zipfile.ZipFile(_wheel(dist)).read(f"{info}/METADATA").decode()
    assert "License-Expression: BSD-3-Clause" in metadata


def _readme_snippet() -> str:
    """The README's first python block that computes control information from integer labels."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    return next(code for code in blocks if "control_information(" in code)


SMOKE = """
import sys
from pathlib import Path

import gymnasium
import numpy as np

import domains.mediated
import infocontrol

for module in (infocontrol, domains.mediated):
    assert Path(module.__file__).is_relative_to(sys.prefix), module.__file__

exec(compile(Path(sys.argv[1]).read_text(), "README.md", "exec"))
assert np.isfinite(ci.expected) and ci.expected > 0, ci.expected

env = gymnasium.make(domains.mediated.ENV_ID)
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
assert env.observation_space.contains(obs)
print(infocontrol.__version__, sorted(k for k in ("study", "plotting") if k in dir(infocontrol)))
"""


def test_installed_wheel_runs_the_readme_snippet_and_a_domain_outside_the_checkout(
    dist, tmp_path
):
    venv = tmp_path / "fresh"
    _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp_path)
    python = venv / "bin" / "python"
    purelib = _run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))",
                   cwd=tmp_path).stdout.strip()
    # The dependencies come from this environment; the package itself only from the wheel.
    deps = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (Path(purelib) / "_test_wheel_dependencies.pth").write_text("\n".join(sorted(deps)) + "\n")
    _run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index",
         "--disable-pip-version-check", _wheel(dist), cwd=tmp_path)

    snippet = tmp_path / "snippet.py"
    snippet.write_text(_readme_snippet())
    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = _run(python, "-c", SMOKE, snippet, cwd=away, env=env)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert out.stdout.strip() == f"{project['version']} ['plotting', 'study']"
