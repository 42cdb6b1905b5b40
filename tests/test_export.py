"""Export (control/export.py, ``ifl-hybrid export``): the symbolic hybrid ``idm``, its generated C built in a clean
folder with the system compiler, and the BRNN residual as ONNX, each against the torch model on real windows."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import torch

from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.cli import main
from ifl_hybrid.control.export import (
    C_NAME,
    DENSE_LOOP,
    DENSE_LOOP_REORDERED,
    ddq_filter,
    generate_c,
    idm_function,
    residual_module,
)
from ifl_hybrid.control.gru_kernel import KERNEL_NAME
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.derivatives import parse_ddq
from ifl_hybrid.data.windows import DataConfig, make_windows, prepare_trajectory
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import HybridModel, ModelConfig, build_model, paper_scaling
from ifl_hybrid.robot import RobotSpec

H, L, ROWS = 8, 25, 400   # a narrow GRU keeps the generated C small: the compile dominates the test time


def _run(tmp: Path, left_arm, prior_feature: bool = False, seed: int = 3, stage_on: Path | None = None,
         gain: float = 0.0) -> Path:
    """A hybrid checkpoint (nominal prior + spring) whose random weights give residuals of up to ~10 N m;
    ``stage_on``: a recording the linear stage is fitted on (its first ROWS rows); ``gain``: model.history-gain."""
    model = build_model(ModelConfig("hybrid", hidden=H, prior_feature=prior_feature, linear_stage=stage_on is not None,
                                    history_gain=gain), paper_scaling(left_arm), seed=seed)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(2.0)
        g = torch.Generator().manual_seed(seed)  # the test's own stream (build_model forks the global one)
        model.net.head.weight.uniform_(-0.5, 0.5, generator=g)  # the hybrid's head starts at zero: give it weights
    if stage_on is not None:
        assert isinstance(model, HybridModel)
        traj = load_trajectory(stage_on).slice(0, ROWS)
        model.fit_stage(make_windows([prepare_trajectory(traj, left_arm, 100.0, model.make_prior(left_arm))], L))
    return save_checkpoint(tmp / f"run-{int(prior_feature)}-{int(stage_on is not None)}", model, robot=RobotSpec(),
                           data=DataConfig())


def _real_windows(left_arm, valencia_slice, model):
    """Every window of the first ROWS rows of a real recording, prepared as training does (prior, ddq by
    the run's estimator on the whole file), and the torch model's torque there in float64 (prior + residual)."""
    traj = load_trajectory(valencia_slice / "Random_ang_vel_torq.csv").slice(0, ROWS)
    prep = prepare_trajectory(traj, left_arm, 100.0, model.make_prior(left_arm))
    h = L // 2
    idx = np.arange(h, ROWS - h)[:, None] + np.arange(-h, h + 1)[None, :]   # (N, L) rows of each window
    assert prep.prior is not None
    q, dq, prior = prep.q[idx], prep.dq[idx], prep.prior[idx]
    s = model.scaling
    x = (np.concatenate([q, dq], -1) - s.input_low()) / s.input_range()
    if model.config.prior_feature:
        x = np.concatenate([x, s.scale_torque(prior)], -1)
    if model.config.history_gain:  # the relative history, by hand: [x_k, g (x_k - x_centre)]
        x = np.concatenate([x, model.config.history_gain * (x - x[:, h][:, None])], -1)
    with torch.no_grad():
        out = model.double().net(torch.as_tensor(x)).numpy()
    model.float()
    base = prior[:, h]
    if isinstance(model, HybridModel) and model.config.linear_stage:  # the stage's features, by hand
        dqc = dq[:, h]
        phi = np.concatenate([prior[:, h], q[:, h], dqc, np.tanh(dqc / 0.02), np.tanh(dqc / 0.2)]
                             + [dq[:, h + k] - dqc for k in range(-h, h + 1) if k != 0] + [np.ones((len(q), 1))], 1)
        base = base + phi @ model.stage_coef.double().numpy()
    scale = model.residual_scale() if isinstance(model, HybridModel) else s.residual_max()
    return q, dq, prior, base + out * scale


def _evaluate(f, q, dq) -> np.ndarray:
    """idm (casadi Function or external) on N windows (N, L, n) at once -> (N, n)."""
    N, _, n = q.shape
    args = [np.asarray(a).transpose(2, 0, 1).reshape(n, -1) for a in (q, dq)]
    return np.asarray(f.map(N)(*args)).T


@pytest.mark.parametrize("stage,gain", [(False, 0.0), (True, 0.0), (True, 10.0)],
                         ids=["prior", "prior+stage", "prior+stage+history"])
def test_idm_equals_torch_on_real_windows(tmp_path, left_arm, valencia_slice, stage, gain):
    recording = valencia_slice / "Random_ang_vel_torq.csv"
    ckpt = load_checkpoint(_run(tmp_path, left_arm, stage_on=recording if stage else None, gain=gain))
    q, dq, prior, ref = _real_windows(left_arm, valencia_slice, ckpt.model)
    f = idm_function(ckpt.model, ckpt.model.make_prior(left_arm), ckpt.data.ddq, 100.0)
    assert f.name_in() == ["q_window", "dq_window"] and f.size_in(0) == (7, L) and f.size_out(0) == (7, 1)
    tau = _evaluate(f, q, dq)
    print(f"idm: max |residual| {np.abs(ref - prior[:, L // 2]).max():.2f} N m, max |idm - torch float64| "
          f"{np.abs(tau - ref).max():.2e} N m")
    assert np.abs(ref - prior[:, L // 2]).max() > 1.0          # the residual matters
    assert np.abs(tau - ref).max() < 1e-5
    # the generated C has the dense product loop reordered (this CasADi writes the loop generate_c expects)
    c, _ = generate_c(f, tmp_path / "c", "idm")
    assert DENSE_LOOP_REORDERED in c.read_text() and DENSE_LOOP not in c.read_text()
    # the FIR filter is the estimator's centre-sample derivative: a quadratic's slope is exact
    w = ddq_filter(parse_ddq("savgol:2:0.21"), 100.0, L)
    t = (np.arange(L) - L // 2) / 100.0
    assert abs(w @ (0.3 + 2.0 * t + 5.0 * t**2) - 2.0) < 1e-9 and np.count_nonzero(w) == 21


def test_idm_refuses_what_it_cannot_serve(tmp_path, left_arm):
    ckpt = load_checkpoint(_run(tmp_path, left_arm, prior_feature=True))
    with pytest.raises(ConfigError, match="prior-feature"):
        idm_function(ckpt.model, ckpt.model.make_prior(left_arm))
    with pytest.raises(ConfigError, match="only a Savitzky-Golay"):
        ddq_filter(parse_ddq("spline:4"), 100.0, L)
    with pytest.raises(ConfigError, match="longer than the 25-sample window"):
        ddq_filter(parse_ddq("savgol:2:0.3"), 100.0, L)


@pytest.mark.slow
def test_exported_c_builds_in_a_clean_folder_and_equals_torch(tmp_path, left_arm, valencia_slice):
    run = _run(tmp_path, left_arm, gain=10.0)   # the kernel reads the relative history too (F = 28)
    out = tmp_path / "export"
    assert main(["export", str(run), "--format", "c", "--out", str(out), "--cflags=-O0"]) == 0
    sources = [f"{C_NAME}.c", f"{C_NAME}.h", f"{C_NAME}_jac.c", f"{C_NAME}_jac.h", f"{KERNEL_NAME}.c"]
    assert {p.name for p in out.iterdir()} == {*sources, f"lib{C_NAME}.so", "idm.json"}
    clean = tmp_path / "clean"                       # only the C sources and headers: no toolkit, no casadi
    clean.mkdir()
    for name in sources:
        shutil.copy(out / name, clean)
    cc = shutil.which("gcc")
    assert cc is not None, "the system compiler gcc is needed"
    subprocess.run([cc, "-O0", "-fPIC", "-shared", "-o", "libidm.so", f"{C_NAME}.c", f"{C_NAME}_jac.c",
                    f"{KERNEL_NAME}.c", "-lm"], cwd=clean, check=True, env={"PATH": "/usr/bin:/bin"})
    ckpt = load_checkpoint(run)
    q, dq, _, ref = _real_windows(left_arm, valencia_slice, ckpt.model)
    for lib in (clean / "libidm.so", out / f"lib{C_NAME}.so"):
        idm = ca.external("idm", str(lib))
        err = np.abs(_evaluate(idm, q, dq) - ref).max()
        print(f"exported idm (float32 kernel) vs torch float64: {err:.1e} N m")
        assert err < 2e-5          # measured 3.5e-6 N m (the network's float32 rounding)
    # the Jacobian jac_idm against central differences of the compiled idm (steps of 1e-3: the float32 kernel's
    # rounding, ~1e-6 N m, would swamp smaller ones) and the float64 MX model's exact Jacobian, on one real window
    idm = ca.external("idm", str(clean / "libidm.so"))
    jac = ca.external("jac_idm", str(clean / "libidm.so"))
    Q, DQ = q[40].T, dq[40].T
    blocks = [np.asarray(J) for J in jac(Q, DQ, 0)]
    exact = [np.asarray(J) for J in idm_function(ckpt.model, ckpt.model.make_prior(left_arm), ckpt.data.ddq,
                                                 100.0).jacobian()(Q, DQ, 0)]
    for k, J in enumerate(blocks):
        err = np.abs(J - exact[k]).max() / np.abs(exact[k]).max()
        print(f"jac_idm block {k} vs the float64 MX Jacobian: {err:.1e} of its largest entry")
        assert err < 1e-5                                                 # measured 6e-9, 7e-8
        for col in (12 * 7 + 1, 10 * 7 + 3, 20 * 7 + 5):                   # vec(window) columns, column-major
            step = np.zeros(7 * L)
            step[col] = 1e-3
            args = [Q.reshape(-1, order="F"), DQ.reshape(-1, order="F")]
            hi, lo = list(args), list(args)
            hi[k], lo[k] = args[k] + step, args[k] - step
            fd = (np.asarray(idm(*(a.reshape((7, L), order="F") for a in hi)))
                  - np.asarray(idm(*(a.reshape((7, L), order="F") for a in lo)))).ravel() / 2e-3
            assert np.abs(fd).max() > 1e-3
            np.testing.assert_allclose(J[:, col], fd, atol=2e-3 * max(1.0, np.abs(fd).max()))


def test_onnx_residual_equals_torch(tmp_path, left_arm, valencia_slice):
    ort = pytest.importorskip("onnxruntime")
    run = _run(tmp_path, left_arm, prior_feature=True, gain=10.0)
    out = tmp_path / "onnx"
    assert main(["export", str(run), "--format", "onnx", "--out", str(out)]) == 0
    ckpt = load_checkpoint(run)
    q, dq, prior, ref = _real_windows(left_arm, valencia_slice, ckpt.model)
    sess = ort.InferenceSession(str(out / "residual.onnx"), providers=["CPUExecutionProvider"])
    feed = {"q": q.astype(np.float32), "dq": dq.astype(np.float32), "prior": prior.astype(np.float32)}
    res = sess.run(["residual"], feed)[0]
    assert res.shape == (len(q), 7)
    print(f"ONNX residual: max |r| {np.abs(res).max():.2f} N m, max |ONNX - torch float64| "
          f"{np.abs(res - (ref - prior[:, L // 2])).max():.2e} N m")
    np.testing.assert_allclose(res, ref - prior[:, L // 2], rtol=0, atol=1e-5)
    with torch.no_grad():  # and the exported module itself, float32
        mine = residual_module(ckpt.model)(*(torch.as_tensor(feed[k]) for k in ("q", "dq", "prior"))).numpy()
    np.testing.assert_allclose(mine, res, rtol=0, atol=1e-5)
