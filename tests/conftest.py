"""Shared fixtures: the reference rig is compiled once per session."""

import pytest

from twin.rig import Rig, load_rig


@pytest.fixture(scope="session")
def rig() -> Rig:
    return load_rig()
