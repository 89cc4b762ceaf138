"""Fixtures of the trace tests."""
from __future__ import annotations

import pytest

from can_io.codec import Codec, load_codec


@pytest.fixture(scope="session")
def codec() -> Codec:
    return load_codec()
