"""The fast and the compiled estimator backends held to the filterpy reference over the scenario
catalogue: one scenario of each kind, and the whole catalogue (slow: about 100 simulator drives
each). The bundled drive and the filter's gate: test/unit/test_estimator_backends.py and
test/unit/test_estimator_compiled.py."""

from __future__ import annotations

from typing import Any

import pytest
from backend_pair import check_scenario, scenarios

BACKENDS = ["fast", "compiled"]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("sc", list(scenarios(every=False)))
def test_one_scenario_of_each_kind(sc: Any, backend: str) -> None:
    check_scenario(sc, backend=backend)


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("sc", list(scenarios(every=True)))
def test_every_scenario(sc: Any, backend: str) -> None:
    check_scenario(sc, backend=backend)
