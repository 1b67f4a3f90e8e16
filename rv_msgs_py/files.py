"""Writing a result file whole or not at all: an interrupted or failed write (Ctrl-C, a full disk, an exception in
the writer) leaves no truncated file under the name a reader would take for a finished one. Reading a YAML file with
one error for every way the file itself can fail (read_yaml)."""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any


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


class YamlFileError(ValueError):
    """A YAML file that cannot be read or parsed: `where` (the path, a byte offset, or a line and column) and `why`;
    each reader wraps it in its own error (a parameter file's ParameterError, a CSV mapping's MappingError, ...)."""

    def __init__(self, path: str | Path, where: str, why: str) -> None:
        super().__init__(f"{path}: {why}" if where == str(path) else f"{path}: {where}: {why}")
        self.path = str(path)
        self.where = where
        self.why = why


# A number with an exponent but no decimal point or no exponent sign (1e8, 2.5e6, 1e+8): YAML 1.2 reads it as a
# float, pyyaml's YAML 1.1 as a string, so that `crank_bearing_stiffness_n_m: [1e8, 2e8]` in a study was refused as
# "'1e8': must be a finite number". read_yaml's loader takes it as the float it is.
EXPONENT_FLOAT = r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"


@functools.cache
def _loader() -> type:
    """pyyaml's SafeLoader with YAML 1.2's floats of an exponent (EXPONENT_FLOAT) added, as its own subclass (the
    resolver table is the class's: SafeLoader itself is left as it is); made once, at the first file read."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(EXPONENT_FLOAT), list("-+0123456789."))
    return Loader


def read_yaml(path: str | Path, what: str) -> Any:
    """The YAML document in `path` (None for an empty file); YamlFileError for a file that cannot be read (the OS's
    reason), is not UTF-8 text (where the first bad byte is) or is not valid YAML (the line and column, pyyaml's
    problem in one line). what: the kind of file, in the reasons ("rig config": "cannot read rig config: ...").
    A number written with an exponent is a float however it is written (1e8: EXPONENT_FLOAT)."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise YamlFileError(p, str(p), f"cannot read {what}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise YamlFileError(p, f"byte {exc.start}", f"not UTF-8 text ({exc.reason}): a {what} file is YAML") from None
    try:
        return yaml.load(text, Loader=_loader())  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        raise YamlFileError(p, where, f"not valid YAML: {getattr(exc, 'problem', None) or exc}") from None
