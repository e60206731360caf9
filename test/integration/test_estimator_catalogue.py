"""The fast estimator backend held to the filterpy reference over the scenario catalogue: one
scenario of each kind, and the whole catalogue (slow: about 100 simulator drives). The bundled drive
and the filter's gate: test/unit/test_estimator_backends.py."""

from __future__ import annotations

from typing import Any

import pytest
from backend_pair import check_scenario, scenarios


@pytest.mark.parametrize("sc", list(scenarios(every=False)))
def test_one_scenario_of_each_kind(sc: Any) -> None:
    check_scenario(sc)


@pytest.mark.slow
@pytest.mark.parametrize("sc", list(scenarios(every=True)))
def test_every_scenario(sc: Any) -> None:
    check_scenario(sc)
