"""The studies shipped with rv-rig (`rv-rig sweep NAME`): one YAML file each, named after what it studies."""

from __future__ import annotations

from pathlib import Path


def shipped_studies() -> list[str]:
    """The names of the shipped studies (this package's *.yaml files), sorted."""
    from importlib import resources

    return sorted(f.name.removesuffix(".yaml") for f in resources.files(__name__).iterdir()
                  if f.name.endswith(".yaml"))


def shipped_study_file(name: str) -> Path | None:
    """The shipped study `name`'s YAML file, or None if no shipped study has that name."""
    from importlib import resources

    f = Path(str(resources.files(__name__).joinpath(f"{name}.yaml")))
    return f if f.is_file() else None
