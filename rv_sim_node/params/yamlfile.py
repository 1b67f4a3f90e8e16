"""Reading a parameter file (reducer, rig configuration, test program, study): every way the file itself can fail
is a ParameterError naming it, before any field is looked at."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rv_msgs_py.files import YamlFileError, read_yaml
from rv_sim_node.params.errors import ParameterError, Problem


def read_yaml_file(path: str | Path, what: str) -> Any:
    """The YAML document in `path` (None for an empty file). ParameterError, field `<file>`, for a file that cannot
    be read (the OS's reason), is not UTF-8 text (where the first bad byte is) or is not valid YAML (the line and
    column): rv_msgs_py.files.read_yaml's. what: the kind of file, in the message ("rig config": "cannot read rig
    config: ...")."""
    try:
        return read_yaml(path, what)
    except YamlFileError as exc:
        raise ParameterError(str(path), [Problem("<file>", exc.where, exc.why)]) from None


def require_mapping(data: object, source: str) -> dict:
    """data, if it is a mapping (a file's top level); else ParameterError saying what it is instead."""
    if isinstance(data, dict):
        return data
    what = "the file is empty" if data is None else f"a {type(data).__name__}"
    raise ParameterError(source, [Problem("<file>", what, "top level must be a mapping of fields")])
