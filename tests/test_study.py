"""The study engine (infocontrol.study): declaring units, seeding, running, resuming, assembling,
command lines. Its rank statistics (correlation_over_runs, pooled_spearman, holm) are tested in
tests/test_study_statistics.py."""

import argparse
import json
import math
from dataclasses import dataclass
from functools import partial

import numpy as np
import pytest
import xarray as xr

from infocontrol import study
from infocontrol.exceptions import StoreWarning
from infocontrol.results import StoreWriteError


# --------------------------------------------------------------------------------------------
# grid
# --------------------------------------------------------------------------------------------
def test_grid_varies_the_last_axis_fastest_and_carries_the_fixed_fields():
    units = study.grid("learn", {"run": range(2), "frame": ["a", "b", "c"]}, steps=10, lam=0.9)
    assert [(u["run"], u["frame"]) for u in units] == [
        (0, "a"), (0, "b"), (0, "c"), (1, "a"), (1, "b"), (1, "c"),
    ]  # fmt: skip
    assert all(u["kind"] == "learn" and u["steps"] == 10 and u["lam"] == 0.9 for u in units)
    assert study.grid("mi", {"run": [3]}) == [{"kind": "mi", "run": 3}]


@pytest.mark.parametrize("axes", [{"steps": [1, 2]}, {"kind": [1]}])
def test_grid_rejects_an_axis_that_repeats_a_fixed_field_or_kind(axes):
    with pytest.raises(ValueError, match="'axes' parameter of grid"):
        study.grid("learn", axes, steps=10)


def test_grid_rejects_an_empty_axis_naming_it():
    with pytest.raises(ValueError, match=r"'axes' parameter of grid has empty axes: \['frame'\]"):
        study.grid("learn", {"run": range(2), "frame": []})


# --------------------------------------------------------------------------------------------
# unit_seed
# --------------------------------------------------------------------------------------------
def _state(seq):
    return seq.generate_state(4).tolist()


def test_unit_seed_is_the_sequence_reached_by_nested_spawns():
    spawned = np.random.SeedSequence(2017).spawn(3)[1].spawn(5)[4].spawn(2)[0]
    assert _state(study.unit_seed(2017, 1, 4, 0)) == _state(spawned)
    assert _state(study.unit_seed(2017)) == _state(np.random.SeedSequence(2017))


def test_unit_seed_does_not_depend_on_how_many_units_there_are():
    few, many = np.random.SeedSequence(5).spawn(3), np.random.SeedSequence(5).spawn(300)
    assert _state(few[2]) == _state(many[2]) == _state(study.unit_seed(5, 2))
    assert _state(study.unit_seed(5, 2)) != _state(study.unit_seed(5, 3))


@pytest.mark.parametrize(("args", "name"), [((-1,), "root"), ((1, -2), "key"), ((1.5,), "root")])
def test_unit_seed_rejects_bad_input_naming_the_parameter(args, name):
    with pytest.raises((TypeError, ValueError), match=f"'{name}' parameter of unit_seed"):
        study.unit_seed(*args)


# --------------------------------------------------------------------------------------------
# run_study
# --------------------------------------------------------------------------------------------
def noisy_unit(unit: dict) -> xr.Dataset:
    """A unit whose numbers come from its seed alone (module level: workers import it)."""
    gen = np.random.default_rng(study.unit_seed(unit["seed"], unit["run"]))
    values = gen.standard_normal(3) + unit["shift"]
    return xr.Dataset(
        {"value": (("item", "run", "draw"), values[None, None, :])},
        coords={"item": [unit["item"]], "run": [unit["run"]]},
    )


def _units(**fixed):
    return study.grid("toy", {"run": range(3), "item": ["a", "b"]}, seed=11, shift=1.0, **fixed)


def _log(out):
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


def test_run_study_resumes_computing_nothing_the_second_time(tmp_path):
    units = _units()
    first = study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=False)
    assert (first.computed, first.reused, first.complete, first.missing) == (6, 0, True, 0)
    assert first.computed_indices == list(range(6)) and first.wall_time > 0
    again = study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=False)
    assert (again.computed, again.reused, again.complete) == (0, 6, True)
    for a, b in zip(first.results, again.results, strict=True):
        xr.testing.assert_identical(a, b)


def test_run_study_select_runs_a_part_and_loads_the_rest(tmp_path):
    units = _units()
    part = study.run_study(noisy_unit, units, tmp_path, select=lambda u: u["item"] == "a",
                           executor="serial", progress=False)  # fmt: skip
    assert (part.computed, part.complete, part.missing) == (3, False, 3)
    assert [r is None for r in part.results] == [False, True] * 3
    assert part.computed_indices == [0, 2, 4]
    rest = study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=False)
    assert (rest.computed, rest.reused, rest.complete) == (3, 3, True)
    assert rest.computed_indices == [1, 3, 5]


def test_run_study_quarantines_a_damaged_unit_and_recomputes_it(tmp_path):
    units = _units()
    first = study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=False)
    victim = sorted((tmp_path / "units").glob("[!.]*.nc"))[2]
    victim.write_bytes(victim.read_bytes()[:100])  # truncated: a file, but not a unit
    with pytest.warns(StoreWarning, match="1 stored unit"):
        again = study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=False)
    assert (again.computed, again.reused, len(again.quarantined)) == (1, 5, 1)
    assert (tmp_path / "units" / "quarantine").is_dir()
    for a, b in zip(first.results, again.results, strict=True):
        xr.testing.assert_identical(a, b)
    log = _log(tmp_path)
    assert [(r["units_stored_before"], r["units_stored_after"]) for r in log] == [(0, 6), (5, 6)]
    assert [r["units_quarantined"] for r in log] == [0, 1]


def test_run_study_appends_one_runs_jsonl_line_per_invocation(tmp_path, capsys):
    units = _units()
    study.run_study(noisy_unit, units, tmp_path, executor="serial", progress=True,
                    log={"scale": "toy", "seed": 11}, note="seed 11, scale toy")  # fmt: skip
    assert f"6 units (0 already in {tmp_path / 'units'}), seed 11, scale toy" in (
        capsys.readouterr().err
    )
    (record,) = _log(tmp_path)
    assert record["scale"] == "toy" and record["seed"] == 11
    assert record["status"] == "finished" and record["wall_seconds"] > 0
    assert (record["units"], record["units_stored_before"], record["units_stored_after"]) == (
        6, 0, 6,
    )  # fmt: skip
    assert (record["units_computed"], record["units_quarantined"]) == (6, 0)


def test_run_study_records_an_interruption_and_keeps_finished_units(tmp_path):
    calls = []

    def fails_on_the_third(unit):
        calls.append(unit)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return noisy_unit(unit)

    with pytest.raises(KeyboardInterrupt):
        study.run_study(fails_on_the_third, _units(), tmp_path, executor="serial", progress=False)
    (record,) = _log(tmp_path)
    assert record["status"] == "interrupted (SIGINT)" and record["units_stored_after"] == 2


def test_serial_process_pool_and_dask_local_give_identical_datasets(tmp_path):
    units = _units()

    def combined(name, **kw):
        res = study.run_study(noisy_unit, units, tmp_path / name, progress=False, **kw)
        assert res.complete and res.computed == len(units)
        return study.combine(res.results)

    serial = combined("serial", executor="serial")
    pool = combined("pool", executor=None, n_jobs=2)
    xr.testing.assert_identical(pool, serial)
    pytest.importorskip("dask.distributed")
    # The factory is opened inside run_study (a cluster's start is timed) and closed after.
    dask = combined("dask", executor=partial(study.make_executor, dask_local=2))
    xr.testing.assert_identical(dask, serial)
    assert _log(tmp_path / "dask")[0]["status"] == "finished"


def test_run_study_rejects_bad_input_naming_the_parameter(tmp_path):
    with pytest.raises(TypeError, match="'fn' parameter of run_study"):
        study.run_study("not a function", _units(), tmp_path)
    with pytest.raises(TypeError, match="'units' parameter of run_study"):
        study.run_study(noisy_unit, [1, 2], tmp_path)
    with pytest.raises(TypeError, match="'select' parameter of run_study"):
        study.run_study(noisy_unit, _units(), tmp_path, select="a")
    with pytest.raises(ValueError, match="'n_jobs' parameter of run_study"):
        study.run_study(noisy_unit, _units(), tmp_path, n_jobs=0)
    (tmp_path / "a_file").write_text("")
    with pytest.raises(StoreWriteError, match="out"):
        study.run_study(noisy_unit, _units(), tmp_path / "a_file", executor="serial")
    assert not (tmp_path / "units").exists()  # nothing was run or made


def test_make_executor_and_its_name():
    from contextlib import ExitStack

    with ExitStack() as stack:
        assert study.make_executor(stack, jobs=1) == "serial"
        assert study.make_executor(stack, jobs=0) is None  # the default pool, all cores
        assert study.make_executor(stack, jobs=2) is None
    assert study.executor_name(jobs=1) == "serial"
    assert study.executor_name(jobs=0) == "process pool (all cores)"
    assert study.executor_name(jobs=2) == "process pool (2 cores)"
    assert study.executor_name(dask_local=3) == "dask-local 3"
    assert study.executor_name(dask="tcp://h:8786") == "dask tcp://h:8786"


# --------------------------------------------------------------------------------------------
# combine, sem, ranks
# --------------------------------------------------------------------------------------------
def _part(item, run, value):
    return xr.Dataset({"m": (("item", "run"), [[value]])}, coords={"item": [item], "run": [run]},
                      attrs={"unit": "dropped"})  # fmt: skip


def test_combine_sorts_runs_orders_labels_and_replaces_attrs():
    parts = [_part("b", 1, 4.0), _part("a", 0, 1.0), _part("b", 0, 3.0), _part("a", 1, 2.0)]
    ds = study.combine(parts, order={"item": ["b", "a"]}, attrs={"config": "{}"})
    assert ds["run"].values.tolist() == [0, 1] and ds["item"].values.tolist() == ["b", "a"]
    assert ds["m"].values.tolist() == [[3.0, 4.0], [1.0, 2.0]]
    assert ds.attrs == {"config": "{}"}


def test_combine_gives_nan_for_a_label_no_unit_has():
    ds = study.combine([_part("a", 0, 1.0), _part("a", 1, 2.0)], order={"item": ["a", "c"]})
    assert ds["m"].sel(item="a").values.tolist() == [1.0, 2.0]
    assert np.isnan(ds["m"].sel(item="c").values).all()
    with pytest.raises(ValueError, match="'datasets' parameter of combine"):
        study.combine([])


def test_sem_is_the_standard_error_over_runs_and_nan_for_one_run():
    values = np.array([[1.0, 2.0, 4.0], [0.0, 0.0, 3.0]])
    da = xr.DataArray(values, dims=("item", "run"))
    expected = values.std(axis=1, ddof=1) / math.sqrt(3)
    np.testing.assert_allclose(study.sem(da).values, expected)
    assert np.isnan(study.sem(da.isel(run=[0]))).all()
    with pytest.raises(ValueError, match="'dim' parameter of sem"):
        study.sem(da, dim="frame")


def test_ranks_put_the_largest_first_and_break_ties_by_position():
    assert study.ranks([0.1, 3.0, 2.0]).tolist() == [3, 1, 2]
    assert study.ranks([1.0, 1.0, 0.0, 1.0]).tolist() == [1, 2, 4, 3]
    with pytest.raises(ValueError, match="'values' parameter of ranks"):
        study.ranks([[1.0, 2.0]])


# --------------------------------------------------------------------------------------------
# config_parser
# --------------------------------------------------------------------------------------------
@dataclass
class Settings:
    scale: str = "small"
    """Preset."""
    runs: int = 2
    """Independent runs."""
    rate: float = 0.5
    """A rate in [0, 1]."""
    name: str = "plugin"
    """An estimator."""
    items: tuple[str, ...] = ("a", "b")
    """Items compared."""
    widths: tuple[float, float] = (2.0, 8.0)
    """Two widths."""
    progress: bool = True
    """Show progress."""
    out: str = "results/small"
    """Output directory."""


PRESETS = {"small": {}, "large": {"runs": 20}}


def make(scale, **given):
    cfg = Settings(scale=scale, **{**PRESETS[scale], **given})
    if not 0 <= cfg.rate <= 1:
        raise ValueError(f"The 'rate' option must be in [0, 1]. Got {cfg.rate!r} instead.")
    return cfg


def _parser(**kw):
    return study.config_parser(Settings, scales=tuple(PRESETS), prog="toy", description="demo",
                               choices={"name": ("plugin", "grassberger")}, **kw)  # fmt: skip


def test_config_parser_converts_types_tuples_and_bools():
    parser = _parser()
    argv = ["--runs", "3", "--rate", "0.25", "--items", "b", "a", "c", "--widths", "1", "4",
            "--no-progress", "--name", "grassberger"]  # fmt: skip
    args = parser.parse_args(argv)
    assert vars(args) == {
        "scale": "small", "runs": 3, "rate": 0.25, "name": "grassberger",
        "items": ["b", "a", "c"], "widths": [1.0, 4.0], "progress": False, "out": None,
    }  # fmt: skip
    assert parser.parse_args([]).runs is None  # left out: the scale's value
    cfg = parser.parse_config(make, ["--scale", "large", "--items", "c"])
    assert (cfg.scale, cfg.runs, cfg.items, cfg.progress) == ("large", 20, ("c",), True)


def test_config_parser_help_shows_the_docs_the_defaults_and_the_choices(capsys):
    with pytest.raises(SystemExit):
        _parser(default_label="small").parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Independent runs. (small: 2)" in text and "{plugin,grassberger}" in text
    assert "--progress, --no-progress" in text and "{small,large}" in text


@pytest.mark.parametrize(
    ("argv", "option"),
    [(["--runs", "x"], "--runs"), (["--name", "other"], "--name"), (["--scale", "huge"], "--scale"),
     (["--widths", "a", "b"], "--widths"), (["--rate", "2"], "'rate'"),
     (["--out", "A_FILE"], "--out")],
)  # fmt: skip
def test_a_bad_value_exits_2_with_one_line_naming_the_option(tmp_path, capsys, argv, option):
    (tmp_path / "A_FILE").write_text("")
    argv = [str(tmp_path / a) if a == "A_FILE" else a for a in argv]
    parser = _parser(types={"out": study.writable_directory})
    with pytest.raises(SystemExit) as exc:
        parser.parse_config(make, argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("usage: toy") and err[-1].startswith("toy: error: ")
    assert option in err[-1] and "Traceback" not in "\n".join(err)


def test_a_type_checks_the_presets_value_too(tmp_path, capsys):
    (tmp_path / "A_FILE").write_text("")

    def make_into_a_file(scale, **given):
        return make(scale, **{"out": str(tmp_path / "A_FILE"), **given})

    parser = _parser(types={"out": study.writable_directory})
    with pytest.raises(SystemExit) as exc:
        parser.parse_config(make_into_a_file, [])
    assert exc.value.code == 2
    assert "argument --out: " in capsys.readouterr().err
    assert parser.parse_config(make_into_a_file, ["--out", str(tmp_path / "new")]).out == str(
        tmp_path / "new"
    )


def test_writable_directory_says_why_not():
    with pytest.raises(argparse.ArgumentTypeError, match="names a file"):
        study.writable_directory(__file__)
