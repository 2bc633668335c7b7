"""Writing files atomically: a run killed at any moment leaves the old file or the new one,
never a torn one."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` into a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path, str(os.getpid()))
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def remove_stale_temporaries(path: Path) -> None:
    """Delete the temporary files of :func:`write_atomic` beside ``path`` that a writer killed
    mid-write (SIGKILL, a lost machine) left; call it only where no other process writes
    ``path``."""
    path = Path(path)
    for tmp in path.parent.glob(_temporary(path, "*").name):
        tmp.unlink(missing_ok=True)


def _temporary(path: Path, writer: str) -> Path:
    """The temporary file beside ``path`` of the process ``writer`` (a pid, or a glob)."""
    return path.with_name(f".{path.name}.{writer}.tmp")


def write_json_atomic(path: Path, payload: dict) -> None:
    write_atomic(path, lambda tmp: tmp.write_text(json.dumps(payload, indent=1)))
