"""Fixtures of the trace tests."""
from __future__ import annotations

import pytest

from can_io.codec import Codec, load_codec
from can_io.mf4 import load_mf4


@pytest.fixture(scope="session")
def codec() -> Codec:
    return load_codec()


load_mf4()  # python-can's MF4 classes, used directly by the tests (can_io.mf4)
