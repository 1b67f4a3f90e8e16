"""The studies shipped with rv-rig (`rv-rig sweep NAME`): one YAML file each, named after what it studies."""

from __future__ import annotations


def shipped_studies() -> list[str]:
    """The names of the shipped studies (this package's *.yaml files), sorted."""
    from importlib import resources

    return sorted(f.name.removesuffix(".yaml") for f in resources.files(__name__).iterdir()
                  if f.name.endswith(".yaml"))
