"""The package's promises that no single module owns."""

import subprocess
import sys

import numpy as np
import pytest

import infocontrol
from infocontrol import _random, _validation


def test_import_does_not_pull_heavy_optional_modules():
    code = (
        "import sys, infocontrol, infocontrol.learning; "
        "bad = [m for m in ('pymunk', 'matplotlib', 'dask', 'distributed') if m in sys.modules]; "
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_all_names_exist():
    for name in infocontrol.__all__:
        assert hasattr(infocontrol, name), name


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
