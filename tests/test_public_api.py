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
