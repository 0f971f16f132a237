"""Shared fixtures: the repository's paths and the AUV model (read once per session)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
AUV = ROOT / "models" / "auv" / "auv.wmod"


@pytest.fixture(scope="session")
def auv():
    from verifier.wmod import read_wmod

    return read_wmod(AUV)
