"""Fixtures of the mission-file tests: a scratch folder with the unit cube mesh, made the current directory."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).parents[2]


@pytest.fixture
def mission_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """tmp_path as the current directory, with meshes/cube.obj (a unit cube, 12 triangles) in it."""
    (tmp_path / "meshes").mkdir()
    shutil.copy(DATA / "meshes" / "cube.obj", tmp_path / "meshes" / "cube.obj")
    monkeypatch.chdir(tmp_path)
    return tmp_path
