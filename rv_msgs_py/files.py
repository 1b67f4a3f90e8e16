"""Writing a result file whole or not at all: an interrupted or failed write (Ctrl-C, a full disk, an exception in
the writer) leaves no truncated file under the name a reader would take for a finished one."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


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
