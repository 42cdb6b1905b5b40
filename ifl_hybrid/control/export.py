"""The trained model out of Python: one ``casadi.Function`` ``idm``, generated C, and the residual as ONNX.

``idm_function(model, prior, ddq, rate_hz)`` is the whole model of a checkpoint as

    idm(q_window, dq_window) -> tau
        q_window:  (n, L) joint positions, rad; column k is the sample at t_c + (k - h) / rate_hz
                   (h = L // 2: column h is the centre t_c, the last column the newest sample)
        dq_window: (n, L) joint velocities, rad/s, same columns
        tau:       (n, 1) the model's torque at t_c, N m (prior + spring + residual, scaled as trained)

The prior's acceleration at the centre is estimated inside from ``dq_window``, as training
estimated it: the Savitzky-Golay derivative of the run's ``data.ddq`` estimator at the model
rate is, away from a file's ends, a fixed FIR filter over the window's middle samples
(``scipy.signal.savgol_coeffs``). It equals the torch model's prior exactly on files recorded
at the model rate (the real 100 Hz recordings); a run whose estimator is not a Savitzky-Golay
one, or whose filter is longer than the window, or a model with ``prior_feature`` (the prior
at every column, whose filters leave the window) is refused with a ConfigError: use
``model_function`` (q, dq, ddq windows) for those.

``export_c(run, out)`` writes, with CasADi's code generator, ``ifl_hybrid_idm.c`` and ``.h`` (the
function ``idm``) and ``ifl_hybrid_idm_jac.c`` and ``.h`` (its Jacobian ``jac_idm``: inputs q_window,
dq_window, tau (the nominal output, not read); outputs d tau / d q_window and d tau / d dq_window,
each (n, n L), columns in ``vec`` order of the window, column-major), ``ifl_hybrid_gru.c``: the BRNN
as a generated float32 kernel (control/gru_kernel.py: the network's input features (F, L) -> its raw
output, with its own reverse-mode Jacobian ``jac_ifl_hybrid_gru``), which ``idm`` and ``jac_idm`` call
as a CasADi external (the features, the prior, the spring, the ddq filter and the decode stay CasADi
code: ``model_function`` builds them around the kernel), the shared library ``libifl_hybrid_idm.so``
of all three, compiled with the system's ``gcc`` (the C needs only libm), and ``idm.json`` (joints,
window, rate, estimator, the kernel, the compile commands). Two CasADi sources because the Jacobian's
code is large (the RNEA's reverse sweep in 7 directions, ~16,000 lines for Baxter) and ``gcc -O2``
spends minutes on it: ``idm`` is compiled ``-O2`` (``IDM_CFLAGS``), ``jac_idm`` ``-O1``
(``JAC_CFLAGS``), the kernel ``-O2`` (``KERNEL_CFLAGS``: it picks its AVX-512 / AVX2 / generic
code at run time); ``cflags`` replaces all three. ``kernel=False`` writes the BRNN as CasADi code
instead (float64, ~25x slower), ``double=True`` builds the kernel in float64.
``export_onnx(run, out)`` writes the BRNN residual as ``residual.onnx``
(inputs q, dq [, prior] of shape (B, L, n); output the residual in N m, or the torque for a pure
BRNN), the network as torch.nn.GRU modules exported by ``torch.onnx.export``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ifl_hybrid.control.c_build import compile_c
from ifl_hybrid.control.casadi_model import CasadiModel, Network, brnn_expr, model_function
from ifl_hybrid.control.gru_kernel import KERNEL_CFLAGS, KERNEL_NAME, CompiledKernel, compiled_kernel
from ifl_hybrid.data.derivatives import DdqEstimator, as_ddq
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.hybrid import BRNNModel, HybridModel
from ifl_hybrid.prior.choice import QuasiStaticPrior
from ifl_hybrid.torque_model import TorqueModel

C_NAME = "ifl_hybrid_idm"
"""Stem of the generated files: ifl_hybrid_idm.c, .h, ifl_hybrid_idm_jac.c, .h, libifl_hybrid_idm.so."""
IDM_CFLAGS = ("-O2",)
JAC_CFLAGS = ("-O1",)
DENSE_LOOP = """    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<nrow_x; ++j) {
        for (k=0; k<ncol_x; ++k) {
          z[j + i*nrow_x] += x[j + k*nrow_x] * y[k + i*ncol_x];
        }
      }
    }"""
"""CasADi's dense product z += x y (casadi_mtimes_dense, untransposed): for a GRU's (3H, H) weights times its
state, the innermost loop is a chain of dependent additions into one z element (88 % of idm's time)."""
DENSE_LOOP_REORDERED = """    for (i=0; i<ncol_y; ++i) {
      for (k=0; k<ncol_x; ++k) {
        casadi_real y_ki = y[k + i*ncol_x];
        for (j=0; j<nrow_x; ++j) {
          z[j + i*nrow_x] += x[j + k*nrow_x] * y_ki;
        }
      }
    }"""
"""The same product with the k and j loops swapped: every z element receives the same products in the same
order (the same sums), but the innermost loop runs down a column, independent elements, which vectorises."""


def ddq_filter(estimator: DdqEstimator, rate_hz: float, window: int) -> np.ndarray:
    """Weights w (L,) with ``ddq(t_c) = w @ dq_window[j]`` (rad/s^2 from rad/s), the estimator's centre-sample
    derivative at ``rate_hz`` as an FIR filter over a ``window``-sample window (ConfigError when it is none)."""
    from scipy.signal import savgol_coeffs

    if estimator.method != "savgol":
        raise ConfigError(f"data.ddq {estimator}: only a Savitzky-Golay estimator is a filter over the window; "
                          "idm needs one (or use the q, dq, ddq form, model_function)")
    assert estimator.order is not None
    estimator.check(rate_hz)
    w = estimator.samples(rate_hz)
    if w > window:
        raise ConfigError(f"data.ddq {estimator}: its {w}-sample filter at {rate_hz:g} Hz is longer than the "
                          f"{window}-sample window")
    c = savgol_coeffs(w, estimator.order, deriv=1, delta=1.0 / rate_hz, use="dot")
    weights = np.zeros(window)
    weights[window // 2 - w // 2: window // 2 + w // 2 + 1] = c
    return weights


def idm_function(model: BRNNModel, prior: TorqueModel | None, ddq: DdqEstimator | str | None = None,
                 rate_hz: float = 100.0, expand: bool = False, network: Network = brnn_expr) -> ca.Function:
    """``idm(q_window, dq_window) -> tau`` of a trained model (module docstring); ``ddq``: the run's
    ``data.ddq`` (None or ``auto``: the default at ``rate_hz``). ``expand``: as one SX Function (not with a
    compiled kernel). ``network``: the BRNN as MX operations (default) or a ``CompiledKernel`` (gru_kernel.py),
    which the Function then calls (and must outlive it)."""
    if model.config.prior_feature:
        raise ConfigError("model.prior-feature: the prior at every window column needs ddq beyond the window; "
                          "idm serves models without it (use model_function's q, dq, ddq form)")
    if expand and network is not brnn_expr:
        raise ConfigError("idm_function: expand=True needs the MX network (a compiled kernel has no SX form)")
    cm: CasadiModel = model_function(model, prior, rate_hz, network=network)
    n, L = cm.n, cm.window
    q, dq = ca.MX.sym("q_window", n, L), ca.MX.sym("dq_window", n, L)
    if prior is None or isinstance(prior, QuasiStaticPrior):
        ddq_c = ca.MX.zeros(n, 1)     # not read: the pure BRNN and the quasi-static prior ignore ddq
    else:
        est = as_ddq(None if ddq == "auto" else ddq, rate_hz)
        ddq_c = ca.mtimes(dq, ca.DM(ddq_filter(est, rate_hz, L)))
    ddq_w = ca.repmat(ddq_c, 1, L)    # the prior reads the centre column only (no prior_feature)
    tau = cm.function(q, dq, ddq_w)[0]
    f = ca.Function("idm", [q, dq], [tau], ["q_window", "dq_window"], ["tau"])
    return f.expand() if expand else f


def _checkpoint_idm(run: str | os.PathLike[str], expand: bool = False, kernel: bool = False,
                    double: bool = False) -> tuple[ca.Function, dict[str, Any], Any, CompiledKernel | None]:
    """The checkpoint's idm, its metadata, the checkpoint and (``kernel``) the compiled kernel idm calls
    (``double``: its float64 build)."""
    from ifl_hybrid.checkpoint import load_checkpoint

    ckpt = load_checkpoint(run)
    arm = ckpt.load_arm()
    model = ckpt.model
    prior = model.make_prior(arm)
    k = compiled_kernel(model.net, double=double) if kernel else None
    f = idm_function(model, prior, ckpt.data.ddq, ckpt.data.rate_hz, expand, brnn_expr if k is None else k)
    meta = {"checkpoint": str(ckpt.path), "model": model.kind, "prior": model.prior_config.to_dict(),
            "joints": list(arm.joint_names), "window": model.window, "rate_hz": ckpt.data.rate_hz,
            "ddq": str(as_ddq(None if ckpt.data.ddq == "auto" else ckpt.data.ddq, ckpt.data.rate_hz)),
            "inputs": {"q_window": [arm.n, model.window], "dq_window": [arm.n, model.window]},
            "outputs": {"tau": [arm.n, 1]}, "units": {"q": "rad", "dq": "rad/s", "tau": "N m"}}
    if k is not None:
        meta["kernel"] = {"name": KERNEL_NAME, "jacobian": f"jac_{KERNEL_NAME}", "source": k.source.name,
                          "precision": "float64" if double else "float32", "features": list(k.shape),
                          "hidden": model.net.hidden, "outputs": model.net.n_outputs}
    return f, meta, ckpt, k


def generate_c(f: ca.Function, out: str | os.PathLike[str], name: str) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` of Function ``f`` into folder ``out``, CasADi's dense product loop
    reordered (``DENSE_LOOP_REORDERED``; left as it is when this CasADi writes it otherwise)."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    cg.add(f)
    cg.generate(str(d) + os.sep)
    c = d / f"{name}.c"
    c.write_text(c.read_text().replace(DENSE_LOOP, DENSE_LOOP_REORDERED))
    return c, d / f"{name}.h"


def export_c(run: str | os.PathLike[str], out: str | os.PathLike[str], compiler: str = "gcc",
             cflags: tuple[str, ...] | None = None, kernel: bool = True, double: bool = False) -> dict[str, Any]:
    """The checkpoint ``run`` as generated C, headers and shared library in folder ``out``; returns idm.json.

    ``kernel``: the BRNN as the generated kernel (``ifl_hybrid_gru.c``, float32; ``double``: float64),
    which idm and jac_idm call; False: as CasADi's generated code (float64, slower)."""
    if double and not kernel:
        raise ConfigError("export: double (the kernel's float64 build) needs the kernel")
    f, meta, _, k = _checkpoint_idm(run, kernel=kernel, double=double)
    c, h = generate_c(f, out, C_NAME)
    cj, hj = generate_c(f.jacobian(), out, f"{C_NAME}_jac")
    lib = Path(out) / f"lib{C_NAME}.so"
    sources = [(c, cflags or IDM_CFLAGS), (cj, cflags or JAC_CFLAGS)]
    files = [c, h, cj, hj]
    if k is not None:
        ck = Path(out) / k.source.name
        shutil.copyfile(k.source, ck)
        sources.append((ck, (*(cflags or KERNEL_CFLAGS), *(("-DIFL_GRU_DOUBLE",) if double else ()))))
        files.append(ck)
    cmds = compile_c(sources, lib, compiler)
    meta.update({"functions": ["idm", "jac_idm"], "files": [p.name for p in (*files, lib)], "compile": cmds})
    (Path(out) / "idm.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def residual_module(model: BRNNModel) -> Any:
    """The BRNN residual as a plain torch module of torch.nn.GRU s (exportable): inputs q, dq [, prior with
    ``prior_feature``], each (B, L, n) in rad, rad/s, N m; output (B, n), N m (the network's residual, or
    the pure BRNN's torque; a hybrid's linear stage is not in it: it is in the C export's ``idm``).
    Float32, weights copied from ``model``."""
    import torch
    from torch import nn

    from ifl_hybrid.models import window_features

    net, s, hybrid = model.net, model.scaling, model.kind == "hybrid"
    h, gain = net.half_window, model.config.network_history_gain

    class Residual(nn.Module):
        low: torch.Tensor
        span: torch.Tensor
        tau_max: torch.Tensor
        r_max: torch.Tensor

        def __init__(self) -> None:
            super().__init__()
            self.fwd, self.bwd = (nn.GRU(net.n_features, net.hidden, batch_first=True) for _ in range(2))
            for gru, state in zip((self.fwd, self.bwd), net.gru_state_dicts(), strict=True):
                gru.load_state_dict(state)
            self.head = nn.Linear(2 * net.hidden, net.n_outputs)
            self.head.load_state_dict(net.head.state_dict())
            r_max = model.residual_scale() if isinstance(model, HybridModel) else s.residual_max()
            for name, value in (("low", s.input_low()), ("span", s.input_range()), ("tau_max", s.tau_max),
                                ("r_max", r_max)):
                self.register_buffer(name, torch.as_tensor(np.asarray(value), dtype=torch.float32))

        def forward(self, q: torch.Tensor, dq: torch.Tensor, *prior: torch.Tensor) -> torch.Tensor:
            x = (torch.cat([q, dq], -1) - self.low) / self.span
            if prior:
                x = torch.cat([x, (prior[0] + self.tau_max) / (2 * self.tau_max)], -1)
            x = window_features(x, gain)
            _, h_f = self.fwd(x[:, : h + 1])
            _, h_b = self.bwd(torch.flip(x[:, h:], [1]))
            out = self.head(torch.cat([h_f[0], h_b[0]], 1))
            return out * self.r_max if hybrid else out * (2 * self.tau_max) - self.tau_max

    return Residual().eval()


def export_onnx(run: str | os.PathLike[str], out: str | os.PathLike[str]) -> dict[str, Any]:
    """The checkpoint's BRNN residual as ``out/residual.onnx`` (opset 17, dynamic batch); returns residual.json."""
    import torch

    from ifl_hybrid.checkpoint import load_checkpoint

    ckpt = load_checkpoint(run)
    model = ckpt.model
    m = residual_module(model)
    n, L = model.scaling.n, model.window
    names = ["q", "dq"] + (["prior"] if model.config.prior_feature else [])
    args = tuple(torch.zeros(1, L, n) for _ in names)
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    path = d / "residual.onnx"
    torch.onnx.export(m, args, str(path), input_names=names, output_names=["residual"], opset_version=17,
                      dynamic_axes={k: {0: "batch"} for k in [*names, "residual"]}, dynamo=False)
    meta = {"checkpoint": str(ckpt.path), "model": model.kind, "file": path.name, "inputs": names,
            "input_shape": ["batch", L, n], "output": "residual" if model.kind == "hybrid" else "torque",
            "units": {"q": "rad", "dq": "rad/s", "prior": "N m", "residual": "N m"},
            "joints": list(model.scaling.joint_names)}
    (d / "residual.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


__all__ = ["C_NAME", "DENSE_LOOP", "DENSE_LOOP_REORDERED", "IDM_CFLAGS", "JAC_CFLAGS", "compile_c", "ddq_filter",
           "export_c", "export_onnx", "generate_c", "idm_function", "residual_module"]
