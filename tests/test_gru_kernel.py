"""The generated BiGRU kernel (control/gru_kernel.py) against torch: every vector path (generic, AVX2, AVX-512
where the CPU has it), float32 and float64 builds, on every window of a real recording; its Jacobian against
torch autograd through torch.nn.GRU (an independent implementation) and central differences."""

from __future__ import annotations

import subprocess

import casadi as ca
import numpy as np
import pytest
import torch

from ifl_hybrid.control.gru_kernel import ISAS, compiled_kernel, kernel_function, kernel_source
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.windows import make_windows, prepare_trajectory
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.models.brnn import BRNN


def _cpu_has(flag: str) -> bool:
    try:
        return flag in open("/proc/cpuinfo").read().split()
    except OSError:
        return False


def _isa_paths() -> list[int]:
    """The vector paths this CPU runs: 1 generic, 2 AVX2 + FMA, 3 AVX-512 (x86-64 only beyond 1)."""
    paths = [1]
    if _cpu_has("avx2") and _cpu_has("fma"):
        paths.append(2)
    if _cpu_has("avx512f"):
        paths.append(3)
    return paths


def _build(net: BRNN, folder, flags: tuple[str, ...]) -> ca.Function:
    src = folder / "k.c"
    src.write_text(kernel_source(net))
    lib = folder / f"lib{abs(hash(flags))}.so"
    subprocess.run(["gcc", "-O2", "-fPIC", "-shared", *flags, "-o", str(lib), str(src)], check=True)
    return kernel_function(lib)


def _torch_reference(net: BRNN):
    """X (L, F) -> out (n_out,): the network as two float64 torch.nn.GRU s and its head (autograd-able)."""
    grus = [torch.nn.GRU(net.n_features, net.hidden, batch_first=True).double() for _ in range(2)]
    for g, state in zip(grus, net.gru_state_dicts(), strict=True):
        g.load_state_dict({k: v.double() for k, v in state.items()})
    w, b = net.head.weight.detach().double(), net.head.bias.detach().double()
    h = net.half_window

    def f(x: torch.Tensor) -> torch.Tensor:
        _, hf = grus[0](x[None, : h + 1])
        _, hb = grus[1](torch.flip(x[None, h:], [1]))
        return w @ torch.cat([hf[0, 0], hb[0, 0]]) + b

    return f


@pytest.fixture(scope="module")
def real_features(left_arm, valencia_full):
    """A 64-unit hybrid (random weights x 2: residuals up to 11 N m) and the features its network reads
    on every window of a whole real recording (the model's own encoding), shape (N, L, F)."""
    model = build_model(ModelConfig("hybrid", hidden=64), paper_scaling(left_arm), seed=5)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(2.0)
        # the hybrid's head starts at zero: give it weights, from a generator of the test's own (build_model
        # forks the global RNG, so the global stream here is whatever earlier tests left: 4.7 N m in one CI run)
        gen = torch.Generator().manual_seed(7)
        model.net.head.weight.uniform_(-0.25, 0.25, generator=gen)
        model.net.head.bias.uniform_(-0.25, 0.25, generator=gen)
    traj = load_trajectory(valencia_full / "Random_ang_vel_torq.csv")
    ws = make_windows([prepare_trajectory(traj, left_arm, 100.0, model.make_prior(left_arm))], model.window)
    enc = model.encode(ws)
    h = model.window // 2
    idx = enc.centres[:, None] + torch.arange(-h, h + 1)[None, :]
    x = enc.rows[idx][..., :-1].double().numpy()             # (N, L, F): the ones column left out
    return model, x


def test_kernel_equals_torch_on_every_window_of_a_real_recording(tmp_path, real_features):
    model, x = real_features
    net = model.net.double()
    with torch.no_grad():
        ref = net(torch.as_tensor(x)).numpy()
    model.float()
    r_max = np.asarray(model.scaling.residual_max())
    N = len(x)
    args = x.transpose(2, 0, 1).reshape(x.shape[2], -1)       # (F, N L): windows side by side
    assert N > 5000 and np.abs(ref * r_max).max() > 5.0       # the whole file; residuals that matter
    for isa in _isa_paths():
        out = np.asarray(_build(model.net, tmp_path, (f"-DIFL_GRU_ISA={isa}",)).map(N)(args)).T
        err = np.abs((out - ref) * r_max).max()
        print(f"ISA {isa}: float32 kernel vs torch float64, max over {N} windows {err:.2e} N m")
        assert err < 2e-5                 # measured 3.9e-6 (generic), 4.1e-6 N m (AVX2, AVX-512), 5,637 windows
    out = np.asarray(_build(model.net, tmp_path, ("-DIFL_GRU_DOUBLE",)).map(N)(args)).T
    err = np.abs((out - ref) * r_max).max()
    print(f"float64 kernel vs torch float64: {err:.2e} N m")
    assert err < 1e-9                     # measured 1.2e-14 N m


@pytest.mark.parametrize("isa", _isa_paths())
def test_kernel_jacobian_equals_autograd(tmp_path, isa):
    """Odd sizes (hidden 20, 21 features, 5 outputs, window 7: every padding path) and both precisions."""
    torch.manual_seed(isa)
    net = BRNN(21, 5, hidden=20, window=7).double()
    f_ref = _torch_reference(net)
    x = torch.rand(7, 21, dtype=torch.float64) * 1.4 - 0.2
    jac_ref = torch.autograd.functional.jacobian(f_ref, x).numpy()              # (5, L, F)
    jac_ref = jac_ref.reshape(5, -1)                                            # column f + F * col
    with torch.no_grad():
        y_ref = f_ref(x).numpy()
    for flags, tol in (((f"-DIFL_GRU_ISA={isa}",), 1e-6), ((f"-DIFL_GRU_ISA={isa}", "-DIFL_GRU_DOUBLE"), 1e-13)):
        k = _build(net, tmp_path, flags)
        X = x.numpy().T
        y = np.asarray(k(X)).ravel()
        J = np.asarray(k.jacobian()(X, 0))
        assert J.shape == (5, 7 * 21)
        scale = np.abs(jac_ref).max()
        print(f"ISA {isa} {flags}: |y - torch| {np.abs(y - y_ref).max():.1e}, |J - autograd| "
              f"{np.abs(J - jac_ref).max():.1e} (|J| {scale:.2f})")
        assert np.abs(y - y_ref).max() < tol         # measured 4e-8 - 7e-8 (float32), 8e-17 (float64)
        assert np.abs(J - jac_ref).max() < tol * scale  # measured 1.5e-8, 3e-17 (|J| up to 0.1)
    # central differences of the float64 build, a few columns
    for col in (0, 3 * 21 + 4, 6 * 21 + 20):
        e = np.zeros(7 * 21)
        e[col] = 1e-6
        hi, lo = (np.asarray(k((x.numpy().reshape(-1) + s * e).reshape(7, 21).T)).ravel() for s in (1, -1))
        np.testing.assert_allclose(J[:, col], (hi - lo) / 2e-6, atol=1e-8)


def test_compiled_kernel_refuses_other_features(left_arm):
    model = build_model(ModelConfig("hybrid", hidden=8), paper_scaling(left_arm), seed=0)
    k = compiled_kernel(model.net)
    assert k.function.size_in(0) == (14, 25) and k.function.size_out(0) == (7, 1)
    with pytest.raises(ConfigError, match=r"features \(14, 25\), got X \(14, 13\)"):
        k(model.net, ca.MX.sym("X", 14, 13))
    with pytest.raises(ConfigError, match="C identifier"):
        kernel_source(model.net, "not a name")
    assert [i.level for i in ISAS] == [1, 2, 3]
