"""Shared fixtures and hypothesis profiles (helpers that tests import live in bundled.py)."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from bundled import VARIANTS

settings.register_profile("ci", max_examples=50, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=50, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(autouse=True, scope="session")
def _xacro_cache(tmp_path_factory):
    """Expanded xacro descriptions cached in the session's temporary folder, not the user's."""
    os.environ["REDRES_CACHE_DIR"] = str(tmp_path_factory.mktemp("xacro-cache"))


@pytest.fixture(params=list(VARIANTS))
def variant(request) -> str:
    return request.param
