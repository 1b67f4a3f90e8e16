"""Writing a result file whole or not at all: an interrupted or failed write (Ctrl-C, a full disk, an exception in
the writer) leaves no truncated file under the name a reader would take for a finished one."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


def unwritable(directory: str | Path) -> str | None:
    """Why files could not be written into `directory` (its missing parts made by the writer, as written_whole
    does), or None if they can: the nearest part of it that exists must be a directory that takes a file (a
    temporary one, tried: the permission bits alone do not tell, e.g. for root). Nothing is left on disk."""
    import tempfile

    there = Path(directory).absolute()
    while not there.exists() and there != there.parent:
        there = there.parent
    if not there.is_dir():
        return f"{there} is a file, not a directory"
    try:
        with tempfile.TemporaryFile(dir=there):
            return None
    except OSError as exc:
        return f"cannot write into {there}: {exc.strerror or exc}"


@contextlib.contextmanager
def written_whole(path: str | Path) -> Iterator[str]:
    """Yields a temporary path beside `path`, with the same suffix (np.savez appends .npz to any other); when the
    block ends normally the temporary file replaces `path` in one rename, else it is removed. The directory is
    created if missing."""
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    temp = final.with_name(f".{final.stem}.partial-{os.getpid()}{final.suffix}")
    try:
        yield str(temp)
        os.replace(temp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temp.unlink()
