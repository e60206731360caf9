"""The fast estimator backend held to the filterpy reference over the whole scenario catalogue
(slow: about 100 simulator drives; one scenario of each kind runs in test/unit/test_estimator_backends.py)."""

from __future__ import annotations

from typing import Any

import pytest
from backend_pair import check_scenario, scenarios


@pytest.mark.slow
@pytest.mark.parametrize("sc", list(scenarios(every=True)))
def test_every_scenario(sc: Any) -> None:
    check_scenario(sc)
