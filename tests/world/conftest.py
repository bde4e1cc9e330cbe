"""World tests run the eager kernels (compile warm-up is too slow for unit tests), except
the ones marked slow that compare the compiled path against the eager one."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _eager_kernels(monkeypatch: pytest.MonkeyPatch, request: pytest.FixtureRequest) -> None:
    if request.node.get_closest_marker("slow") is None:
        monkeypatch.setenv("CENAV_COMPILE", "0")

