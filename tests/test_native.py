"""The native GRU kernels (ifl_hybrid.native): built here, equal to the torch-operations version
and to torch.nn.GRU, NaN in -> NaN out, and a failed build falls back to torch operations."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest
import torch

from ifl_hybrid import native
from ifl_hybrid.models import BRNN
from ifl_hybrid.models.brnn import NATIVE_HIDDEN, gru_kernel


def test_native_kernels_build_and_load_on_this_machine():
    # this machine (and CI) has g++: the fast path must be the one that runs
    assert native.bigru() is not None, "the native GRU kernels did not build (see the warning logged)"
    assert native.library_path().exists()
    assert gru_kernel(64, "cpu") == "native"
    assert gru_kernel(24, "cpu") == "torch"  # a hidden size the kernels are not built for
    with native.disabled():
        assert gru_kernel(64, "cpu") == "torch"


def _forward_backward(net: BRNN, x: torch.Tensor, y: torch.Tensor) -> list[torch.Tensor]:
    net.zero_grad()
    out = net(x)
    ((out - y) ** 2).mean().backward()
    return [out.detach().clone()] + [p.grad.clone() for p in net.parameters()]  # type: ignore[union-attr]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("hidden,batch,window,features", [
    (64, 1, 25, 14), (64, 23, 25, 14), (64, 70, 25, 21), (64, 1030, 25, 14),
    (16, 5, 9, 3), (32, 49, 7, 14), (128, 31, 11, 14), (24, 10, 25, 14),
])
def test_native_equals_torch_operations(hidden, batch, window, features, threads):
    """Forward and every gradient, batches that are not multiples of the kernels' tiles and blocks."""
    prev = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(hidden + batch)
        net = BRNN(features, 7, hidden=hidden, window=window)
        x, y = torch.rand(batch, window, features) * 2 - 1, torch.rand(batch, 7)
        got = _forward_backward(net, x, y)
        with native.disabled():
            ref = _forward_backward(net, x, y)
    finally:
        torch.set_num_threads(prev)
    names = ["output"] + [n for n, _ in net.named_parameters()]
    for name, a, b in zip(names, got, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=2e-4, atol=2e-6, msg=lambda m, n=name: f"{n}: {m}")  # type: ignore[misc]


def test_saturated_gates_and_nan_propagation():
    torch.manual_seed(3)
    net = BRNN(14, 7)
    x = torch.rand(30, 25, 14)
    with torch.no_grad():
        net.weight_ih.mul_(400)  # gates saturate: exp arguments far outside [-87, 88]
    big = net(x)
    with native.disabled():
        torch.testing.assert_close(big, net(x), rtol=1e-5, atol=1e-5)
    assert bool(torch.isfinite(big).all())
    with torch.no_grad():
        net.weight_hh[0, 5, 3] = float("nan")
    out = net(x)
    assert bool(torch.isnan(out).all()), "a NaN weight must give NaN outputs, not be clamped away"
    out.sum().backward()
    assert bool(torch.isnan(net.weight_hh.grad).any())  # type: ignore[arg-type]


def test_failed_build_falls_back_to_torch_operations(tmp_path):
    """No working compiler: a warning naming the failure, and training still runs (torch operations)."""
    code = (
        "import torch; from ifl_hybrid import native; from ifl_hybrid.models import BRNN\n"
        "from ifl_hybrid.models.brnn import gru_kernel\n"
        "assert native.bigru() is None\n"
        "assert gru_kernel(64, 'cpu') == 'torch'\n"
        "net = BRNN(14, 7); net(torch.rand(4, 25, 14)).sum().backward()\n"
        "assert net.weight_hh.grad is not None\n"
    )
    env = {**os.environ, "CXX": "/bin/false", "IFL_HYBRID_NATIVE_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "native GRU kernels unavailable" in proc.stderr and "building bigru.cpp failed" in proc.stderr
    assert not any((tmp_path / "cache").glob("*.so")), "no library may be left by a failed build"
    assert not any((tmp_path / "cache").glob(".build-*")), "the build's temporary folder must be removed"


def test_native_hidden_sizes_are_the_kernels():
    src = native.BIGRU_CPP
    for h in NATIVE_HIDDEN:
        assert f"case {h}:" in src


def test_backward_runs_the_version_the_forward_ran():
    torch.manual_seed(4)
    net = BRNN(14, 7)
    x = torch.rand(12, 25, 14)
    out = net(x)  # native forward
    with native.disabled():
        out.sum().backward()  # must still use the native backward (its saved tensors)
    got = [p.grad.clone() for p in net.parameters()]  # type: ignore[union-attr]
    net.zero_grad()
    with native.disabled():
        net(x).sum().backward()
    for a, b in zip(got, (p.grad for p in net.parameters()), strict=True):
        torch.testing.assert_close(a, b, rtol=2e-4, atol=2e-6)


AVX2_CHECK = """
import torch
from ifl_hybrid import native
from ifl_hybrid.models import BRNN
assert native.bigru() is not None, "the AVX2 build failed"
for hidden, batch in ((16, 7), (64, 70), (128, 25)):
    torch.manual_seed(hidden)
    net = BRNN(14, 7, hidden=hidden)
    x, y = torch.rand(batch, 25, 14), torch.rand(batch, 7)
    res = []
    for ctx in (None, native.disabled):
        net.zero_grad()
        if ctx:
            with ctx():
                out = net(x); ((out - y) ** 2).mean().backward()
        else:
            out = net(x); ((out - y) ** 2).mean().backward()
        res.append([out.detach()] + [p.grad.clone() for p in net.parameters()])
    for a, b in zip(*res):
        torch.testing.assert_close(a, b, rtol=2e-4, atol=2e-6)
print("ok")
"""


@pytest.mark.skipif(platform.machine() != "x86_64", reason="an x86-64 instruction-set level")
def test_avx2_build_equals_torch_operations(tmp_path):
    """The kernels' other register blocking (8-float vectors, 16 registers), built for AVX2 only."""
    env = {**os.environ, "IFL_HYBRID_NATIVE_ARCH": "x86-64-v3", "IFL_HYBRID_NATIVE_CACHE": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", AVX2_CHECK], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr[-3000:]
    assert len(list(tmp_path.glob("bigru-*.so"))) == 1


def test_packaged_source_is_the_cpp_file():
    """bigru.cpp is the kernel's source; the string the FAB carries (bigru_source.BIGRU_CPP) is the same text."""
    from pathlib import Path

    from ifl_hybrid.native import bigru_source

    cpp = Path(bigru_source.__file__).with_name("bigru.cpp")
    assert cpp.is_file() and cpp.read_text() == bigru_source.BIGRU_CPP
