"""Every tool imports and every benchmark subcommand parses its arguments (a tool that rots fails here)."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import tools
import tools.bench
from tools.bench.__main__ import SUBCOMMANDS, dispatch

MODULES = sorted({m.name for m in pkgutil.walk_packages(tools.__path__, "tools.")})


def test_every_tool_is_found() -> None:
    assert {"tools.imports", "tools.make_site_meshes", "tools.bench.run", "tools.bench.planhash"} <= set(MODULES)
    assert {f"tools.bench.{m}" for m in SUBCOMMANDS.values()} <= set(MODULES)


OPTIONAL = {"ompl", "pymoo", "casadi", "matplotlib"}
"""The ``bench`` extra: a tool that needs one of these is skipped where it is not installed."""


@pytest.mark.parametrize("name", MODULES)
def test_every_tool_imports(name: str) -> None:
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] not in OPTIONAL:
            raise
        pytest.skip(f"{name} needs {exc.name} (pip install -e '.[bench]')")


@pytest.mark.parametrize("sub", sorted(SUBCOMMANDS))
def test_every_benchmark_subcommand_parses(sub: str, capsys: pytest.CaptureFixture[str]) -> None:
    test_every_tool_imports(f"tools.bench.{SUBCOMMANDS[sub]}")
    with pytest.raises(SystemExit) as info:
        dispatch([sub, "--help"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m tools.bench {sub}")
