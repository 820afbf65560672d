"""Give the committed units of a store their digests, once, after checking they are unchanged.

    python paper/stamp_units.py                       # paper/results/paper/units
    python paper/stamp_units.py --units paper/results/paper/units

Units written before the store kept digests (``<key>.nc`` without ``<key>.nc.sha256``) are not
trusted: a runner quarantines and recomputes them. For committed units there is a better witness
than recomputing hours of work: git. Each unit without a digest must be byte-identical to the
blob committed in HEAD (its git object id is recomputed from the file's bytes), and then
``UnitStore.stamp_legacy`` writes its sidecar. Run ``python paper/verify_units.py --count 2`` and
``--kind learn --count 1`` first to check that the current code still recomputes them. A unit
that is not committed, or differs from HEAD, stops the script (exit 1) before anything is written.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from infocontrol.results import UnitStore  # noqa: E402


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=Path, default=ROOT / "paper/results/paper/units")
    args = parser.parse_args(argv)
    if not args.units.is_dir():
        parser.error(f"argument --units: {args.units} is not a directory")
    blobs = committed_blobs(args.units)
    legacy = [p for p in sorted(args.units.glob("[!.]*.nc")) if not Path(f"{p}.sha256").exists()]
    changed = [p.name for p in legacy if blobs.get(p.name) != git_blob_id(p.read_bytes())]
    if changed:
        print(f"{len(changed)} unit(s) are not committed or differ from HEAD, e.g. {changed[0]}; "
              "nothing stamped")  # fmt: skip
        return 1
    stamped = UnitStore(args.units).stamp_legacy()
    print(f"{len(stamped)} unit(s) identical to HEAD given digests in {args.units}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
