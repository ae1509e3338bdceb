"""Shared fixtures: the FMUs are built once per session into build/fmus (skipped when up to date)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def fmu_dir():
    from orchestrator.fmu_build import DEFAULT_OUT, build_all

    build_all(DEFAULT_OUT, progress=lambda s: None)
    return DEFAULT_OUT
