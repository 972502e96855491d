"""Output files (`--record`, `--snapshot`, `replay --out/--gif`): checked before any work, written atomically.

One rule for every output, as the Rust tools (`swarm-train`, `swarm-node keys`) do: missing parent folders
are created up front, and a path that still cannot be written is refused before connecting or drawing, as
one line naming the flag and the path. Pictures go to a temporary file beside the target and are renamed
over it, so a failed write never leaves half a file and never replaces a good one; a picture that still
cannot be written is saved in the temporary directory instead of being lost.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable


class OutputError(Exception):
    """An output path that cannot be written; the message names the flag and the path."""


def prepare(path: Path, flag: str) -> Path:
    """Creates `path`'s missing parent folders and proves a file can be created there; the path, or an
    OutputError saying why not."""
    if path.is_dir():
        raise OutputError(f"{flag} {path}: is a folder; give a file name")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{flag} {path}: cannot create the folder {parent}: {e.strerror or e}") from None
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as e:
        raise OutputError(f"{flag} {path}: cannot write in {parent}: {e.strerror or e}") from None
    return path


def write_atomic(path: Path, write: Callable[[str], None]) -> Path:
    """Calls `write(temp_path)`, then renames the temporary file to `path`; returns where the file is.

    If the folder went away or filled up since `prepare`, the file is written to the temporary directory
    instead and an OutputError names both places (the picture is kept, not lost)."""
    try:
        return _write_via_temp(path, path.parent, write)
    except OSError as e:
        folder = Path(tempfile.mkdtemp(prefix="swarm-observer-"))
        fallback = _write_via_temp(folder / path.name, folder, write)
        raise OutputError(f"writing {path}: {e.strerror or e}; saved it as {fallback} instead") from None


def _write_via_temp(path: Path, folder: Path, write: Callable[[str], None]) -> Path:
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; an output gets the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
