"""Give the committed units the digest of the code that made them, checked against HEAD.

    python paper/stamp_units.py                      # paper/results/{paper,paper-v2,study}
    python paper/stamp_units.py --results paper/results/paper-v2
    python paper/stamp_units.py --check 0            # without recomputing a sample first

A unit's identity is its configuration and the digest of the code that computes it
(``infocontrol.study.code_digest`` of the unit function given to ``run_study``): a stored unit
is reused only if its sidecar (``<key>.nc.sha256``) records today's digest. The committed units
were computed by the code committed at HEAD (``paper/verify_units.py`` recomputes them
identically); this script records that in their sidecars, and never touches a unit's bytes:

1. Every unit file, and its sidecar, must be committed and byte-identical to HEAD (their git
   object ids are recomputed from the files' bytes).
2. The unit function's digest is computed from HEAD's committed code (``git archive`` into a
   temporary directory, imported by a fresh interpreter) and must equal the working tree's: a
   unit function changed and not yet committed stops the script (other edits of the same file,
   a command line say, do not change the digest and do not stop it).
3. A sample is recomputed with today's code and compared value by value by
   ``paper/verify_units.py`` (``--check N``: the first N MI and N learning units; 0 skips).
4. A unit without a sidecar gets one (``UnitStore.stamp_legacy``); then every sidecar records
   ``code`` (the digest), ``code_commit`` (HEAD) and ``code_python`` (the interpreter's minor
   version: another one compiles other bytecode, hence other digests) (``UnitStore.stamp_code``).

Anything refused exits 1 before a file is written. Run it after a commit that changes a unit
function without changing its results (``verify_units`` decides that); a change that alters
results bumps ``RESULTS_VERSION`` and reruns the grid instead. What the digest cannot see (a
library function that a unit calls) is what ``verify_units`` covers.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(PAPER))
sys.path.insert(0, str(ROOT / "examples"))

import reproduce_table1 as rt1  # noqa: E402
import validation_study as vs  # noqa: E402
import verify_units  # noqa: E402

from domains.mediated.units import run_unit  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402
from infocontrol.study import code_digest  # noqa: E402

# The committed stores and whose units they hold: the Table 1 grid's, or the validation study's.
STORES = {"paper": "table1", "paper-v2": "table1", "study": "study"}
FUNCTIONS = {"table1": run_unit, "study": vs.run_unit}
# Imported by a fresh interpreter from HEAD's files alone (argv: the exported tree, the kind).
HEAD_DIGEST = """
import sys
root = sys.argv[1]
sys.path[:0] = [root, root + "/examples"]
import infocontrol
from infocontrol.study import code_digest
if sys.argv[2] == "study":
    import validation_study as module
else:
    from domains.mediated import units as module
for m in (infocontrol, module):
    assert m.__file__.startswith(root), f"{m.__name__} imported from {m.__file__}, not HEAD's"
print(code_digest(module.run_unit))
"""


def git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def committed_blobs(directory: Path) -> dict[str, str]:
    """File name -> git object id in HEAD, for the files of ``directory``."""
    out = subprocess.run(
        ["git", "ls-tree", "HEAD", f"{directory.resolve().relative_to(ROOT)}/"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    blobs = {}
    for line in out.splitlines():
        meta, path = line.split("\t", 1)
        blobs[Path(path).name] = meta.split()[2]
    return blobs


def git_blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def head_digest(kind: str) -> str:
    """The digest of the unit function as committed in HEAD (not as the working tree has it)."""
    with tempfile.TemporaryDirectory(prefix="stamp-units-") as tmp:
        archive = Path(tmp) / "head.tar"
        paths = ["infocontrol", "domains", "examples", "paper/study"]
        subprocess.run(["git", "archive", "-o", str(archive), "HEAD", *paths], cwd=ROOT, check=True)
        tree = Path(tmp) / "tree"
        with tarfile.open(archive) as tar:
            tar.extractall(tree, filter="data")
        done = subprocess.run([sys.executable, "-c", HEAD_DIGEST, str(tree), kind], cwd=tmp,
                              capture_output=True, text=True)  # fmt: skip
        if done.returncode != 0:
            raise RuntimeError(f"HEAD's unit code cannot be imported: {done.stderr[-2000:]}")
        return done.stdout.strip().splitlines()[-1]


def has_plain_mi_units(results: Path) -> bool:
    """Whether the Table 1 grid's first MI unit is stored without the kNN estimate."""
    first = next(u for u in rt1.build_units(rt1.results_config(results)) if u["kind"] != "learn")
    return UnitStore(results / "units").check(first) != "missing"


def refusal(results: Path, kind: str, check: int) -> str:
    """Why ``results``'s units cannot be stamped with today's digest, or ''."""
    units = results / "units"
    blobs = committed_blobs(units)
    files = sorted(units.glob("[!.]*.nc")) + sorted(units.glob("[!.]*.nc.sha256"))
    changed = [p.name for p in files if blobs.get(p.name) != git_blob_id(p.read_bytes())]
    if changed:
        return f"{len(changed)} file(s) are not committed or differ from HEAD, e.g. {changed[0]}"
    if not files:
        return "no units"
    now, head = code_digest(FUNCTIONS[kind]), head_digest(kind)
    if now != head:
        return (f"the unit code ({FUNCTIONS[kind].__module__}.run_unit) differs from HEAD's "
                f"(digest {now} here, {head} in HEAD): commit it, and verify, first")  # fmt: skip
    argv = ["--results", str(results)]
    if kind == "study":
        argv += ["--study", "--domain", "gridworld"]  # its cheapest units (~1 s each)
    elif not has_plain_mi_units(results):
        argv += ["--knn"]  # the grid's MI units are stored with the kNN estimate (paper-v2)
    for unit_kind in ("mi", "learn") if check else ():
        if verify_units.main([*argv, "--kind", unit_kind, "--count", str(check)]) != 0:
            return f"a recomputed {unit_kind} unit differs from the stored one (above)"
    return ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=Path(__file__).name,
                                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("--results", type=Path, action="append", default=None,
                        help="a results directory (repeatable; default: every committed store)")
    parser.add_argument("--study", action="store_true",
                        help="with --results: the validation study's units (default: by name)")
    parser.add_argument("--check", type=int, default=1,
                        help="MI and learning units to recompute first (1 of each; 0: none)")
    args = parser.parse_args(argv)  # fmt: skip
    if args.check < 0:
        parser.error(f"argument --check: must be >= 0; got {args.check}")
    chosen = args.results or [PAPER / "results" / name for name in STORES]
    kinds = {}
    for results in chosen:
        if not (results / "units").is_dir():
            parser.error(f"argument --results: {results / 'units'} is not a directory")
        kinds[results] = "study" if args.study else STORES.get(results.name, "table1")
    commit = git("rev-parse", "HEAD")
    python = "{}.{}".format(*sys.version_info[:2])
    for results, kind in kinds.items():  # every store is checked before any is stamped
        why = refusal(results, kind, args.check)
        if why:
            print(f"{results}: {why}; nothing stamped")
            return 1
    for results, kind in kinds.items():
        store = UnitStore(results / "units")
        legacy = store.stamp_legacy()
        digest = code_digest(FUNCTIONS[kind])
        stamped = store.stamp_code(digest, code_commit=commit, code_python=python)
        print(f"{results}: {len(stamped)} of {len(store)} sidecar(s) changed; the digest of "
              f"{FUNCTIONS[kind].__module__}.run_unit at {commit[:12]} is {digest} "
              f"({len(legacy)} legacy unit(s) given their sidecar first)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
