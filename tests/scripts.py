"""Load the example and paper scripts as modules, for the tests that call their functions."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_script(name: str, path, *, reuse: bool = True):
    """Import the script at ``path`` as module ``name``.

    Registered in ``sys.modules`` under ``name``: dataclasses, workers and cloudpickle look a
    module up there by name, as for an installed one. With ``reuse``, a module of that name
    already loaded from the same file (by another test module) is returned instead, so that
    monkeypatching it reaches every test's copy.
    """
    path = Path(path)
    module = sys.modules.get(name)
    if reuse and module is not None and Path(module.__file__).resolve() == path.resolve():
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
