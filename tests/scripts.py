"""Load the example and paper scripts as modules, for the tests that call their functions; run
a script and stop it with SIGTERM."""

import importlib.util
import os
import signal
import subprocess
import sys
import time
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


def sigterm_when(ready, command, env) -> bytes:
    """Run ``command``, send it SIGTERM once ``ready()`` is true, check that it exits 143
    (128 + 15), and return its stderr."""
    # A session of its own: whatever an interrupted start leaves is killed with the group.
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while not ready():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.01)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 143, proc.stderr.read().decode()
        return proc.stderr.read()
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
