"""The package's promises that no single module owns."""

import re
import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest
from packaging.version import Version

import infocontrol
from infocontrol import _random, _validation

SUBMODULES = ("study", "learning", "testing", "plotting")


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_import_does_not_pull_heavy_optional_modules():
    # Touching every lazy submodule, plotting included, still loads none of them.
    code = (
        "import sys, infocontrol, infocontrol.learning; "
        + "; ".join(f"infocontrol.{name}" for name in SUBMODULES)
        + "; bad = [m for m in ('pymunk', 'matplotlib', 'dask', 'distributed') if m in sys.modules]"
        "; print(','.join(bad))"
    )
    assert _run(code) == ""


def test_submodules_are_attributes_after_import_infocontrol():
    # A fresh interpreter (no other test has imported them): for each submodule, whether
    # `import infocontrol` imported it, whether the attribute is the module, whether dir lists it.
    code = (
        "import sys, infocontrol\n"
        f"before = {{n: f'infocontrol.{{n}}' in sys.modules for n in {SUBMODULES!r}}}\n"
        "for n in before:\n"
        "    module = getattr(infocontrol, n)\n"
        "    print(n, before[n], module is sys.modules[f'infocontrol.{n}'], n in dir(infocontrol))"
    )
    # Lazy: not imported by `import infocontrol`, imported and cached on first access, listed.
    assert _run(code).splitlines() == [f"{name} False True True" for name in SUBMODULES]


def test_help_of_a_submodule_works_without_importing_it_first():
    code = (
        "import io, contextlib, infocontrol; buf = io.StringIO()\n"
        "with contextlib.redirect_stdout(buf): help(infocontrol.study)\n"
        "import sys; sys.stdout.write(buf.getvalue())"
    )
    text = _run(code)
    assert "infocontrol.study" in text
    assert "run_study(" in text


def test_unknown_attribute_raises_attribute_error():
    with pytest.raises(AttributeError, match="module 'infocontrol' has no attribute 'nope'"):
        infocontrol.nope  # noqa: B018
    assert not hasattr(infocontrol, "estimator")


def test_version_is_a_release_read_from_pyproject():
    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    declared = Version(pyproject["project"]["version"])
    # A version one can release: no .dev, no pre-release, no local part.
    assert not (declared.is_devrelease or declared.is_prerelease or declared.local), declared
    # Written once, in pyproject; __version__ reads the installed metadata (reinstall after a bump).
    assert Version(infocontrol.__version__) == Version(version("infocontrol")) == declared


def test_license_is_an_spdx_expression_with_its_file():
    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    # A TOML table here makes setuptools print its deprecation banner on every install.
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    assert (root / "LICENSE").read_text().startswith("BSD 3-Clause License")


def test_all_names_exist():
    for name in infocontrol.__all__:
        assert hasattr(infocontrol, name), name


def test_citation_and_changelog_name_the_declared_version():
    root = Path(__file__).resolve().parents[1]
    declared = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    citation = (root / "CITATION.cff").read_text()
    assert re.search(r"^cff-version: 1\.2\.0$", citation, flags=re.M)
    # CITATION.cff cannot read pyproject: this keeps its copy of the version in step.
    assert re.search(r"^version: (\S+)$", citation, flags=re.M).group(1) == declared
    assert "doi: 10.1007/978-3-319-68600-4_9" in citation  # the reference paper
    assert f"## [{declared}]" in (root / "CHANGELOG.md").read_text()


def test_spawned_seeds_are_reproducible_and_distinct():
    a = [s.generate_state(2).tolist() for s in _random.spawn(7, 3)]
    b = [s.generate_state(2).tolist() for s in _random.spawn(7, 3)]
    assert a == b
    assert len({tuple(x) for x in a}) == 3


def test_check_int_names_parameter():
    with pytest.raises(
        ValueError, match="'n_cells' parameter of VoronoiDiscretizer must be an int"
    ):
        _validation.check_int(0, "n_cells", low=1, owner="VoronoiDiscretizer")
    with pytest.raises(TypeError, match="'n_cells'"):
        _validation.check_int(2.5, "n_cells", low=1)


def test_check_labels_rejects_bad_input():
    with pytest.raises(ValueError, match="'x'.*NaN"):
        _validation.check_labels(np.array([0.0, np.nan]), "x")
    with pytest.raises(ValueError, match="'x'.*negative"):
        _validation.check_labels([0, -1], "x")
    with pytest.raises(ValueError, match="'x'.*non-integer"):
        _validation.check_labels([0.5], "x")
    with pytest.raises(ValueError, match="'x' is empty"):
        _validation.check_labels([], "x")
    assert _validation.check_labels([1.0, 2.0], "x").dtype == np.int64
