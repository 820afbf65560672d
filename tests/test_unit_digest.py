"""No stale units (issue 22, item 5): a unit's identity includes a digest of the code that
computes it (infocontrol.study.code_digest), so a study rerun after its unit function changed
recomputes the units instead of returning the old numbers; the committed stores carry the
digest of today's code (paper/stamp_units.py)."""

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import xarray as xr

from infocontrol import study
from infocontrol.exceptions import StoreWarning
from infocontrol.results import OTHER_CODE, UNKNOWN_CODE, DamagedUnitError, UnitStore
from infocontrol.study import code_digest
from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]

# A study of one's own, as the user wrote it: epsilon-greedy choices inside the unit.
OWN_STUDY = '''
import numpy as np
import xarray as xr
from infocontrol.study import unit_seed


def unit(u):
    """An epsilon-greedy bandit run; its return depends on epsilon."""
    epsilon = 0.1
    gen = np.random.default_rng(unit_seed(u["seed"], u["run"]))
    means, total = np.array([0.0, 1.0]), 0.0
    for _ in range(200):
        arm = gen.integers(2) if gen.random() < epsilon else 1
        total += means[arm] + gen.standard_normal()
    return xr.Dataset({"auc": ((), total)}).expand_dims(run=[u["run"]])
'''


def _load(path: Path, name: str):
    """Import ``path`` as module ``name`` (a fresh module object each time)."""
    return load_script(name, path, reuse=False)


def _study(tmp_path, source: str, name: str):
    path = tmp_path / f"{name}.py"
    path.write_text(source)
    return _load(path, name)


def _auc(run):
    return [float(ds["auc"].values[0]) for ds in run.results]


def test_changing_epsilon_inside_the_unit_function_recomputes_the_units(tmp_path):
    units = study.grid("bandit", {"run": range(3)}, seed=7)
    out = tmp_path / "out"
    fn = _study(tmp_path, OWN_STUDY, "own_a").unit
    first = study.run_study(fn, units, out, executor="serial", progress=False)
    same = study.run_study(
        _study(tmp_path, OWN_STUDY, "own_b").unit, units, out, executor="serial", progress=False
    )  # the same code, loaded again: reused
    assert (first.computed, same.computed, same.reused) == (3, 0, 3)
    assert _auc(same) == _auc(first)

    changed = _study(tmp_path, OWN_STUDY.replace("epsilon = 0.1", "epsilon = 0.5"), "own_c")
    with pytest.warns(StoreWarning, match=r"3 made by other code"):
        again = study.run_study(changed.unit, units, out, executor="serial", progress=False)
    assert (again.computed, again.reused) == (3, 0)
    assert _auc(again) != _auc(first)  # the new epsilon's numbers, not the stored ones
    assert len(list((out / "units" / "quarantine").glob("*.nc"))) == 3  # kept, never deleted
    log = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [r["unit_code"] for r in log] == [code_digest(fn)] * 2 + [code_digest(changed.unit)]


def test_a_comment_a_blank_line_or_a_docstring_leaves_the_digest_alone(tmp_path):
    base = _study(tmp_path, OWN_STUDY, "doc_a").unit
    edited = OWN_STUDY.replace("def unit(u):", "\n\n# a comment\ndef unit(u):  # why\n").replace(
        '"""An epsilon-greedy bandit run; its return depends on epsilon."""', '"""Reworded."""'
    )
    assert code_digest(_study(tmp_path, edited, "doc_b").unit) == code_digest(base)


def test_version_is_part_of_the_identity(tmp_path):
    units = study.grid("bandit", {"run": range(2)}, seed=3)
    fn = _study(tmp_path, OWN_STUDY, "ver").unit

    def run(version):
        return study.run_study(fn, units, tmp_path / "out", executor="serial", progress=False,
                               version=version)  # fmt: skip

    assert run(1).computed == 2
    assert run(1).reused == 2
    with pytest.warns(StoreWarning, match="made by other code"):
        assert run("2026-12 data").computed == 2
    with pytest.raises(TypeError, match="'version' parameter of run_study"):
        run(1.5)


# What the digest sees: each variant changes something a result depends on.
HELPERS = """
import functools
SCALE = {scale}
TABLE = ("a", "b")


def helper(x):
    return x * {helper}


def unit(u, offset={default}):
    square = lambda v: v ** {power}
    inner = [helper(v) + SCALE for v in range(3) if v in {{0, 1, {member}}}]
    return sum(inner) + square(u) + offset + len(TABLE)
"""
BASE = dict(scale=1, helper=2, default=0, power=2, member=2)


@pytest.mark.parametrize(
    "change",
    [{"scale": 3}, {"helper": 4}, {"default": 1}, {"power": 3}, {"member": 5}],
    ids=["global constant", "same-module helper", "default", "nested lambda", "set literal"],
)
def test_the_digest_sees_nested_code_helpers_defaults_and_globals(tmp_path, change):
    base = _study(tmp_path, HELPERS.format(**BASE), "helpers_base").unit
    other = _study(tmp_path, HELPERS.format(**{**BASE, **change}), "helpers_other").unit
    assert base(2) != other(2)  # the variants compute something else
    assert code_digest(base) != code_digest(other)


def test_closures_partials_methods_and_callable_instances():
    def make(eps):
        return lambda u: u * eps

    assert code_digest(make(0.1)) == code_digest(make(0.1))
    assert code_digest(make(0.1)) != code_digest(make(0.5))  # the closure cell, by value

    def scaled(u, eps):
        return u * eps

    p = functools.partial(scaled, eps=0.1)
    assert code_digest(p) == code_digest(functools.partial(scaled, eps=0.1))
    assert code_digest(p) != code_digest(functools.partial(scaled, eps=0.5))
    assert code_digest(p) != code_digest(scaled)

    class Unit:
        def __init__(self, eps):
            self.eps = eps

        def __call__(self, u):
            return u * self.eps

        def run(self, u):
            return u * self.eps

    assert code_digest(Unit(0.1)) == code_digest(Unit(0.1))
    assert code_digest(Unit(0.1)) != code_digest(Unit(0.5))  # the instance's attributes
    assert code_digest(Unit(0.1).run) != code_digest(Unit(0.5).run)
    assert code_digest(Unit(0.1).run) != code_digest(Unit(0.1))


def test_a_cloudpickled_function_has_the_digest_of_the_original():
    eps = 0.25

    def unit(u):
        return [v * eps for v in range(u)]

    copy = cloudpickle.loads(cloudpickle.dumps(unit))
    assert copy is not unit and copy(3) == unit(3)
    assert code_digest(copy) == code_digest(unit)


def test_the_digest_does_not_change_once_the_interpreter_specialises_the_code():
    def unit(u):
        return u["x"] * 2.0 + len(u)

    before = code_digest(unit)
    for i in range(5000):  # CPython 3.11 rewrites hot bytecode in place (adaptive)
        unit({"x": float(i)})
    assert code_digest(unit) == before


# Rendered in two processes with different hash seeds, once run as a script (__main__, as
# examples/validation_study.py runs) and once imported (as paper/verify_units.py imports it).
STABLE = """
import sys
import numpy as np
WEIGHTS = np.arange(4.0)
NAMES = frozenset({"alpha", "beta", "gamma", "delta"})


def unit(u, *, kinds=("a", "b")):
    options = {"x", "y", "z", "w"}
    return [n for n in sorted(NAMES | options) if n in {"alpha", "x"}], WEIGHTS.sum(), kinds


if __name__ == "__main__":
    from infocontrol.study import code_digest
    print(code_digest(unit, version="v1"))
"""


def test_the_digest_is_stable_across_processes_hash_seeds_and_module_names(tmp_path):
    script = tmp_path / "stable_study.py"
    script.write_text(STABLE)
    run_as_script = [sys.executable, str(script)]
    imported = [sys.executable, "-c", "import stable_study as s; from infocontrol.study import "
                "code_digest; print(code_digest(s.unit, version='v1'))"]  # fmt: skip
    digests = set()
    for seed, argv in [("1", run_as_script), ("2", run_as_script), ("3", imported)]:
        env = {**os.environ, "PYTHONHASHSEED": seed, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
        done = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=tmp_path,
                              timeout=300, check=True)  # fmt: skip
        digests.add(done.stdout.strip())
    assert len(digests) == 1
    (digest,) = digests
    assert len(digest) == 32 and digest == code_digest(_load(script, "stable_here").unit,
                                                       version="v1")  # fmt: skip


def test_a_library_function_is_seen_by_name_only(tmp_path):
    # The documented limit: another module's code is not hashed (verify_units covers it).
    lib_a = _study(tmp_path, "def step(x):\n    return x + 1\n", "lib_a")
    lib_b = _study(tmp_path, "def step(x):\n    return x + 2\n", "lib_b")
    user = "from {lib} import step\n\ndef unit(u):\n    return step(u)\n"
    a = _study(tmp_path, user.format(lib="lib_a"), "user_a").unit
    b = _study(tmp_path, user.format(lib="lib_b"), "user_b").unit
    assert (a(1), b(1)) == (2, 3)
    assert lib_a.step.__module__ != lib_b.step.__module__
    other = _study(tmp_path, user.format(lib="lib_a").replace("step(u)", "step(u) * 1"), "user_c")
    assert code_digest(a) != code_digest(other.unit)  # but the unit's own change is seen


def test_a_store_written_without_code_digests_is_recomputed_not_reused(tmp_path):
    fn = _study(tmp_path, OWN_STUDY, "legacy_code").unit
    units = study.grid("bandit", {"run": range(2)}, seed=5)
    store = UnitStore(tmp_path / "out" / "units")  # as every store was written before
    for u in units:
        store.save(u, fn(u).assign(auc=lambda d: d.auc + 1000.0))  # numbers this code never made
    with pytest.warns(StoreWarning, match=r"2 made by unknown code \(no code digest\)"):
        run = study.run_study(fn, units, tmp_path / "out", executor="serial", progress=False)
    assert run.computed == 2 and max(_auc(run)) < 1000.0


def test_stamp_code_vouches_for_stored_units_and_refuses_a_damaged_one(tmp_path):
    fn = _study(tmp_path, OWN_STUDY, "stamped").unit
    units = study.grid("bandit", {"run": range(3)}, seed=9)
    out = tmp_path / "out"
    study.run_study(fn, units, out, executor="serial", progress=False)
    refactored = _study(tmp_path, OWN_STUDY.replace("total", "acc"), "refac")  # a rename
    new = code_digest(refactored.unit)
    store = UnitStore(out / "units")
    payloads = {p.name: p.read_bytes() for p in store.directory.glob("*.nc")}
    assert len(store.stamp_code(new, code_commit="abc123")) == 3
    assert {p.name: p.read_bytes() for p in store.directory.glob("*.nc")} == payloads
    record = json.loads(store.digest_path(units[0]).read_text())
    assert (record["code"], record["code_commit"]) == (new, "abc123")
    assert store.stamp_code(new, code_commit="abc123") == []  # nothing left to change
    run = study.run_study(refactored.unit, units, out, executor="serial", progress=False)
    assert (run.computed, run.reused) == (0, 3)

    victim = store.path(units[1])
    victim.write_bytes(victim.read_bytes()[:-10] + b"0123456789")
    sidecars = {p.name: p.read_bytes() for p in store.directory.glob("*.sha256")}
    with pytest.raises(DamagedUnitError, match="digest mismatch"):
        store.stamp_code("f" * 32)
    assert {p.name: p.read_bytes() for p in store.directory.glob("*.sha256")} == sidecars


def test_a_unit_kept_after_a_failed_save_carries_the_code_digest(tmp_path):
    from infocontrol.results import keep_unsaved

    config = {"run": 0}
    kept = keep_unsaved(config, xr.Dataset({"m": 1.0}), code="c" * 32)
    assert UnitStore(kept.parent, code="c" * 32).check(config) == "ok"
    assert UnitStore(kept.parent, code="d" * 32).check(config) == OTHER_CODE
    assert UnitStore(kept.parent).check(config) == "ok"  # a store without code: bytes only
    assert keep_unsaved(config, xr.Dataset({"m": 1.0})).exists()
    assert UNKNOWN_CODE != OTHER_CODE


def test_bad_input_names_the_parameter(tmp_path):
    with pytest.raises(TypeError, match="'fn' parameter of code_digest must be callable"):
        code_digest("unit")
    with pytest.raises(TypeError, match="'version' parameter of code_digest"):
        code_digest(len, version=[1])
    with pytest.raises(TypeError, match="'version' parameter of code_digest"):
        code_digest(len, version=True)
    with pytest.raises(TypeError, match="'code' parameter of UnitStore must be None or a str"):
        UnitStore(tmp_path, code=123)
    with pytest.raises(TypeError, match="'code' parameter of UnitStore.stamp_code"):
        UnitStore(tmp_path).stamp_code(None)
    assert code_digest(len) != code_digest(np.add) != code_digest(np.multiply)


# --------------------------------------------------------------------------------------------
# The reproduction's and the validation study's stores
# --------------------------------------------------------------------------------------------
def test_the_reproduction_stores_the_digest_of_its_unit_function(tmp_path):
    sys.path.insert(0, str(ROOT / "examples"))
    import reproduce_table1 as rt

    from domains.mediated.units import run_unit

    micro = dict(scenarios=("single",), representations=("fsr",), mi_runs=1,
                 mi_transitions=400, mi_cells=10, learn_runs=1, learn_steps=100,
                 n_checkpoints=1, eval_episodes=1, progress=False)  # fmt: skip
    cfg = rt.make_config("smoke", out=str(tmp_path), jobs=1, **micro)
    first = rt.run(cfg)
    records = [json.loads(p.read_text()) for p in (tmp_path / "units").glob("*.sha256")]
    assert len(records) == first["units"]
    assert {r["code"] for r in records} == {code_digest(run_unit)}
    UnitStore(tmp_path / "units").stamp_code("0" * 32)  # as if another version made them
    with pytest.warns(StoreWarning, match="made by other code"):
        again = rt.run(cfg)
    assert (again["computed"], again["reused"]) == (first["units"], 0)


def _committed_stores():
    sys.path.insert(0, str(ROOT / "examples"))
    import validation_study as vs

    from domains.mediated.units import run_unit

    results = ROOT / "paper" / "results"
    return [(results / "paper", run_unit), (results / "paper-v2", run_unit),
            (results / "study", vs.run_unit)]  # fmt: skip


@pytest.mark.parametrize("store", [0, 1, 2], ids=["paper", "paper-v2", "study"])
def test_every_committed_unit_carries_the_digest_of_todays_code(store):
    # After a change to a unit function that alters no result (checked by
    # paper/verify_units.py), paper/stamp_units.py gives the stored units the new digest.
    directory, fn = _committed_stores()[store]
    records = [json.loads(p.read_text()) for p in (directory / "units").glob("*.nc.sha256")]
    assert len(records) == len(list((directory / "units").glob("*.nc"))) > 0
    (python,) = {r["code_python"] for r in records}
    if python != "{}.{}".format(*sys.version_info[:2]):  # other bytecode, other digests
        pytest.skip(f"the committed units are stamped for Python {python}'s bytecode")
    stale = [r for r in records if r.get("code") != code_digest(fn)]
    assert not stale, (
        f"{len(stale)} of {len(records)} units in {directory} carry another code digest than "
        "today's: run paper/verify_units.py on a sample, then paper/stamp_units.py"
    )
    assert all(len(r.get("code_commit", "")) == 40 for r in records)


def test_stamp_code_keeps_the_first_commit_of_an_unchanged_digest(tmp_path):
    store = UnitStore(tmp_path)
    store.save({"run": 0}, xr.Dataset({"m": 1.0}))
    assert len(store.stamp_code("a" * 32, code_commit="first")) == 1
    assert store.stamp_code("a" * 32, code_commit="second") == []  # no churn of the sidecars
    assert json.loads(store.digest_path({"run": 0}).read_text())["code_commit"] == "first"
    assert len(store.stamp_code("b" * 32, code_commit="second")) == 1


def _stamp_units():
    sys.path.insert(0, str(ROOT / "paper"))
    import stamp_units

    return stamp_units


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="needs the git checkout")
def test_stamp_units_computes_the_digest_of_heads_committed_code():
    stamp_units = _stamp_units()
    from domains.mediated.units import run_unit

    # A fresh interpreter importing the files of HEAD (git archive), not the working tree's.
    assert stamp_units.head_digest("table1") == code_digest(run_unit)


def test_stamp_units_refuses_unit_code_that_differs_from_head(monkeypatch, capsys):
    stamp_units = _stamp_units()
    study_dir = ROOT / "paper" / "results" / "study"
    before = {p.name: p.read_bytes() for p in (study_dir / "units").glob("*.sha256")}
    monkeypatch.setattr(stamp_units, "head_digest", lambda kind: "0" * 32)
    assert stamp_units.main(["--results", str(study_dir), "--check", "0"]) == 1
    assert "differs from HEAD's" in capsys.readouterr().out
    after = {p.name: p.read_bytes() for p in (study_dir / "units").glob("*.sha256")}
    assert after == before  # nothing stamped


def test_stamp_units_refuses_units_that_are_not_committed(tmp_path, monkeypatch, capsys):
    stamp_units = _stamp_units()
    fn = _study(tmp_path, OWN_STUDY, "uncommitted").unit
    study.run_study(fn, study.grid("bandit", {"run": [0]}, seed=1), tmp_path / "out",
                    executor="serial", progress=False)  # fmt: skip
    monkeypatch.setattr(stamp_units, "committed_blobs", lambda directory: {})
    assert stamp_units.main(["--results", str(tmp_path / "out"), "--study", "--check", "0"]) == 1
    assert "not committed or differ from HEAD" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        stamp_units.main(["--results", str(tmp_path / "nowhere")])
    with pytest.raises(SystemExit):
        stamp_units.main(["--check", "-1"])


def test_the_validation_study_stores_its_digest_and_verify_units_counts_other_code(
    tmp_path, capsys
):
    sys.path[:0] = [str(ROOT / "examples"), str(ROOT / "paper")]
    import validation_study as vs
    import verify_units

    out = tmp_path / "study"
    vs.run("smoke", vs.Settings(out=str(out), domains=("gridworld",), jobs=1, progress=False))
    records = [json.loads(p.read_text()) for p in (out / "units").glob("*.sha256")]
    assert records and {r["code"] for r in records} == {code_digest(vs.run_unit)}
    argv = ["--study", "--results", str(out), "--domain", "gridworld", "--count", "1"]
    assert verify_units.main(argv) == 0
    assert "another code digest" not in capsys.readouterr().out
    UnitStore(out / "units").stamp_code("0" * 32)
    assert verify_units.main(argv) == 0  # the values still verify: only the digest is old
    assert "1 of them carry another code digest than today's" in capsys.readouterr().out
