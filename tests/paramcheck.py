"""Helpers for the tests of bad parameter files."""

from __future__ import annotations

import pytest

from rv_sim_node.params import ParameterError
from rv_sim_node.params.reducer import reducer_from_dict


def refusal(data: dict) -> str:
    """The message of the ParameterError that a reducer file's data raises at load (the test fails if it loads)."""
    with pytest.raises(ParameterError) as err:
        reducer_from_dict(data, "test.yaml")
    return str(err.value)
