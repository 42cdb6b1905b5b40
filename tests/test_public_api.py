"""The package's public API (``ifl_hybrid.__all__``): every name resolves to its module's object,
and ``import ifl_hybrid`` alone loads none of the heavy libraries."""

from __future__ import annotations

import importlib
import subprocess
import sys

import ifl_hybrid


def test_every_public_name_resolves_to_its_modules_object():
    for name in ifl_hybrid.__all__:
        value = getattr(ifl_hybrid, name)
        assert value is not None, name
        if name != "__version__":
            assert value is getattr(importlib.import_module(ifl_hybrid._LAZY[name]), name), name
    assert set(ifl_hybrid.__all__) <= set(dir(ifl_hybrid))


def test_an_unknown_name_is_an_attribute_error():
    try:
        ifl_hybrid.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("no AttributeError")


def test_importing_the_package_loads_no_heavy_library():
    code = ("import sys, ifl_hybrid; "
            "print(sorted(m for m in ('torch', 'pinocchio', 'flwr', 'casadi', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_every_library_module_is_forbidden_to_import_the_cli():
    """import-linter cannot say 'everything but the cli': its forbidden contract lists the library's
    modules, and this keeps that list complete (a new top-level module must join it)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    contracts = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    listed = {m for c in contracts if c.get("forbidden_modules") == ["ifl_hybrid.cli"] for m in c["source_modules"]}
    package = root / "ifl_hybrid"
    modules = {f"ifl_hybrid.{p.stem}" for p in package.glob("*.py")} | {
        f"ifl_hybrid.{p.parent.name}" for p in package.glob("*/__init__.py")}
    library = modules - {"ifl_hybrid.__init__", "ifl_hybrid.__main__", "ifl_hybrid.demo", "ifl_hybrid.cli"}
    assert library == listed, (sorted(library - listed), sorted(listed - library))
