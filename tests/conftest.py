"""Shared fixtures and hypothesis profiles (helpers that tests import live in bundled.py)."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from bundled import VARIANTS

settings.register_profile("ci", max_examples=50, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=50, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(params=list(VARIANTS))
def variant(request) -> str:
    return request.param
