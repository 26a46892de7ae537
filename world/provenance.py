"""What a command's results depend on, recorded as it runs: the project's modules it imported and the configs and
checkpoints it read (``bench report``'s fingerprints, ``bench.experiments.report``).

Inactive unless ``TRICOD_STAMP_DIR`` is set (``bench report`` sets it for the commands it runs): then every process
of ours (the command, its pool workers, a run's nodes; they inherit the variable) writes, at exit,
``<dir>/<pid>.json`` with its modules and reads.  ``note(path)`` is called where a config or checkpoint is read
(``world.typed_config.read_yaml``, ``agents.checkpoints``).  Pure bookkeeping: no transport, no simulator.
"""

from __future__ import annotations

import atexit
import json
import os
import sys
from pathlib import Path

ENV = "TRICOD_STAMP_DIR"
PACKAGES = ("world", "agents", "bench", "dashboards")
_READS: set[str] = set()


def note(path: str | Path) -> None:
    """A config or checkpoint this process read."""
    if os.environ.get(ENV):
        _READS.add(str(Path(path).resolve()))


def ours() -> dict[str, str]:
    """The project's modules this process imported: name -> source file."""
    out = {}
    for name, mod in list(sys.modules.items()):
        spec = getattr(mod, "__spec__", None)
        if name == "__main__" and spec is not None and spec.name:  # ``python -m bench.runtime.world_server``
            name = spec.name
        f = getattr(mod, "__file__", None)
        if f and name.split(".")[0] in PACKAGES and f.endswith(".py"):
            out[name] = str(Path(f).resolve())
    return out


def _write() -> None:
    d = os.environ.get(ENV)
    if d:
        Path(d).mkdir(parents=True, exist_ok=True)
        (Path(d) / f"{os.getpid()}.json").write_text(json.dumps({"modules": ours(), "reads": sorted(_READS)}))


if os.environ.get(ENV):
    atexit.register(_write)
