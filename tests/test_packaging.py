"""The tested set: pyproject.toml pins every direct dependency, constraints.txt pins everything the install puts in
the venv, the two agree, and the venv this suite runs in holds that set."""
from __future__ import annotations

import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_PIN = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?\s*==\s*([A-Za-z0-9.+!_-]+)\s*(;.*)?$")


def _normalized(name: str) -> str:
    """A distribution name as PEP 503 compares them."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _pins(requirements: list[str], where: str) -> dict[str, str]:
    pins: dict[str, str] = {}
    for requirement in requirements:
        match = _PIN.match(requirement)
        assert match, f"{where}: {requirement!r} is not pinned with =="
        pins[_normalized(match.group(1))] = match.group(3)
    return pins


def _pyproject_pins() -> dict[str, dict[str, str]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    groups = {"build-system": _pins(project["build-system"]["requires"], "build-system.requires"),
              "dependencies": _pins(project["project"]["dependencies"], "project.dependencies")}
    for extra, requirements in project["project"]["optional-dependencies"].items():
        groups[f"extra {extra}"] = _pins(requirements, f"optional-dependencies.{extra}")
    return groups


def _constraints() -> dict[str, str]:
    pins: dict[str, str] = {}
    for number, line in enumerate((ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        match = _PIN.match(text)
        assert match and match.group(2) is None and match.group(4) is None, (
            f"constraints.txt:{number}: {text!r} is not a plain name==version line")
        name = _normalized(match.group(1))
        assert name not in pins, f"constraints.txt:{number}: {name} is pinned twice"
        pins[name] = match.group(3)
    return pins


def test_pyproject_pins_every_dependency_to_the_constraints_version() -> None:
    constraints = _constraints()
    groups = _pyproject_pins()
    # wheel is the build backend's, installed in pip's isolated build environment, never in the venv
    build_only = {"wheel"}
    for group, pins in groups.items():
        for name, version in pins.items():
            if name in build_only:
                continue
            assert name in constraints, f"{group}: {name}=={version} is missing from constraints.txt"
            assert constraints[name] == version, (
                f"{group}: {name}=={version} but constraints.txt pins {name}=={constraints[name]}")
    assert len(constraints) > sum(len(pins) for pins in groups.values()), (
        "constraints.txt should pin the transitive dependencies too")


def test_the_venv_holds_the_tested_set() -> None:
    if sys.prefix == sys.base_prefix:
        pytest.skip("not running in a venv: the interpreter's packages are the system's, not the tested set's")
    prefix = Path(sys.prefix).resolve()
    constraints = _constraints()
    checked = 0
    wrong: list[str] = []
    for dist in importlib.metadata.distributions():
        name = _normalized(dist.metadata["Name"] or "")
        location = Path(str(dist.locate_file(""))).resolve()
        if name not in constraints or prefix not in (location, *location.parents):
            continue  # not pinned (the project itself, a developer's own tools) or outside the venv (a sourced ROS)
        checked += 1
        if dist.version != constraints[name]:
            wrong.append(f"{name} {dist.version} (tested: {constraints[name]})")
    assert not wrong, ("this venv is not the tested set; reinstall with pip install -c constraints.txt ...: "
                       + ", ".join(sorted(wrong)))
    assert checked >= len(_pyproject_pins()["dependencies"]), f"only {checked} pinned distributions found in the venv"


def test_pin_parser_refuses_what_is_not_a_pin() -> None:
    for requirement in ("numpy", "numpy>=2", "numpy~=2.4", "numpy==2.*,<3"):
        with pytest.raises(AssertionError, match="not pinned"):
            _pins([requirement], "test")
    assert _pins(["ros-jazzy-rclpy[fastrtps]==7.1.6", "Py_YAML==6.0.4"], "test") == {
        "ros-jazzy-rclpy": "7.1.6", "py-yaml": "6.0.4"}
