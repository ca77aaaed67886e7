"""The wings' import graph: fleet -> io -> core and no cycle, on this tree; and the check finds both faults."""

from __future__ import annotations

from pathlib import Path

from tools.imports import cycles, import_graph, main, uphill, wing


def test_dependencies_point_downhill_without_cycles() -> None:
    g = import_graph()
    assert uphill(g) == [] and cycles(g) == []
    # the wings are really wired up: fleet uses io and the core, io uses the core
    crossing = {(wing(a), wing(b)) for a, bs in g.items() for b in bs if wing(a) != wing(b)}
    assert crossing == {("uavplan.fleet", "uavplan.io"), ("uavplan.fleet", "uavplan"), ("uavplan.io", "uavplan")}
    assert main([]) == 0


def _tree(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return {"uavplan": root / "core", "uavplan.io": root / "io", "uavplan.fleet": root / "fleet"}


def test_an_uphill_import_and_a_cycle_are_found(tmp_path: Path) -> None:
    wings = _tree(tmp_path, {
        "core/__init__.py": "", "core/a.py": "import numpy\n",
        "io/__init__.py": "", "io/w.py": "def f():\n    from uavplan.fleet.x import g  # function-local\n",
        "fleet/__init__.py": "", "fleet/x.py": "from . import y\ng = 1\n", "fleet/y.py": "from .x import g\n",
        "fleet/z.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from uavplan.io import w\n",
        "fleet/p.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .q import Q\n",
        "fleet/q.py": "from .p import P\n",
    })
    g = import_graph(wings)
    assert uphill(g) == [("uavplan.io.w", "uavplan.fleet.x")]
    # imports for the type checker are edges too: a cycle that only the type checker sees is still a cycle
    assert g["uavplan.fleet.z"] == {"uavplan.io.w"}
    assert sorted(cycles(g)) == [["uavplan.fleet.p", "uavplan.fleet.q"], ["uavplan.fleet.x", "uavplan.fleet.y"]]


def test_the_links_and_the_package_mapping_name_the_same_folders() -> None:
    import tomllib

    import uavplan.fleet
    import uavplan.io

    root = Path(__file__).resolve().parents[2]
    mapping = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    for pkg, module in (("uavplan.fleet", uavplan.fleet), ("uavplan.io", uavplan.io)):
        folder = (root / mapping[pkg]).resolve()
        link = root / "uavplan" / pkg.split(".")[1]
        assert link.is_symlink() and link.resolve() == folder  # the source tree's mapping
        assert Path(module.__file__ or "").resolve().parent == folder  # what Python imports
