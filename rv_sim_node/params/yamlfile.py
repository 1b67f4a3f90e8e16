"""Reading a parameter file (reducer, rig configuration, test program, study): every way the file itself can fail
is a ParameterError naming it, before any field is looked at."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rv_sim_node.params.errors import ParameterError, Problem


def read_yaml_file(path: str | Path, what: str = "") -> Any:
    """The YAML document in `path` (None for an empty file). ParameterError, field `<file>`, for a file that cannot
    be read (the OS's reason), is not UTF-8 text (where the first bad byte is) or is not valid YAML (the line and
    column). what: the kind of file, in the message ("rig config": "cannot read rig config: ...")."""
    p = Path(path)
    kind = f" {what}" if what else ""
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(str(p), [Problem("<file>", str(p), f"cannot read{kind}: {exc.strerror or exc}")]
                             ) from None
    except UnicodeDecodeError as exc:
        raise ParameterError(str(p), [Problem("<file>", f"byte {exc.start}", f"not UTF-8 text ({exc.reason}): "
                                              f"a{kind or ' parameter'} file is YAML")]) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        raise ParameterError(str(p), [Problem("<file>", where, f"not valid YAML: {getattr(exc, 'problem', exc)}")]
                             ) from None


def require_mapping(data: object, source: str) -> dict:
    """data, if it is a mapping (a file's top level); else ParameterError saying what it is instead."""
    if isinstance(data, dict):
        return data
    what = "the file is empty" if data is None else f"a {type(data).__name__}"
    raise ParameterError(source, [Problem("<file>", what, "top level must be a mapping of fields")])
