"""Fixtures shared by the tests that run the native recorder."""

from __future__ import annotations

from pathlib import Path

import pytest
from native_recorder import BuildError, build_recorder


@pytest.fixture(scope="module")
def recorder() -> Path:
    """The native recorder's executable, built from the current sources."""
    try:
        return build_recorder()
    except BuildError as exc:
        pytest.fail(str(exc))
