"""Results files written whole or not at all: write beside the target, then rename over it (``os.replace``), so a
run killed mid-write never leaves a half file that a later ``report`` or ``--resume`` would read."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np


@contextmanager
def replacing(path: Path | str, suffix: str = ""):
    """Yield a temporary path in ``path``'s folder (ending in ``suffix``, for writers that go by the extension);
    on a clean exit it replaces ``path``, on an exception it is deleted."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".part", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # as an ordinary new file (mkstemp makes it private)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path | str, text: str) -> None:
    with replacing(path) as tmp:
        tmp.write_text(text)


def write_json(path: Path | str, obj, indent: int = 2) -> None:
    write_text(path, json.dumps(obj, indent=indent) + "\n")


def savez(path: Path | str, **arrays) -> None:
    with replacing(path, ".npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


def save_npy(path: Path | str, array: np.ndarray) -> None:
    with replacing(path, ".npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, array)
