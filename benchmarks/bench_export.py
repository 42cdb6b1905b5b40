"""Exported model speed against this core's arithmetic floor, side by side in one run.

Goal: with the default export flags, ``idm`` (the Baxter hybrid of the default ``[model]`` table: nominal
prior + s1 spring, the linear stage, a 64-unit BRNN reading the relative history, 28 inputs a step; its BRNN
the generated float32 kernel) <= 2.0x the floor (goal 1.5x), ``jac_idm`` <= 10x ``idm``.

- the model's work per call, counted from its sizes: each GRU direction runs h + 1 steps (13 of the 25-sample
  window), input products (h + 1) 3H F, recurrent h 3H H (the first step has h = 0), and the head 2H n
  multiply-adds; FLOP = 2 x multiply-adds;
- this core's float32 FMA peak, measured here: a register-only loop of independent vector FMAs, the widest
  vectors the CPU has (the kernel's own dispatch: AVX-512, AVX2 + FMA or 128-bit); floor = FLOP / peak;
- the rate at which this core reads the recurrent weights from L2 (they are 2 x 48 KB at H = 64, more than
  L1 holds, and every step reads one direction's all): the time the recurrent steps take to read them once;
- C loops (no Python): thread CPU time (``CLOCK_THREAD_CPUTIME_ID``) per call, median of ``--repeats``, of
  the exported ``idm`` and ``jac_idm`` (default flags), the kernel alone, and today's CasADi-only export
  (``export_c(kernel=False)``: the BRNN as CasADi's generated code, ``-O2``; its ``idm`` only: its
  Jacobian's C takes minutes to compile);
- from Python, process CPU time per call: the exported ``idm`` through ``casadi.external``, onnxruntime
  (one thread, the residual only: ``export --format onnx``), the torch model (net float32 + the Pinocchio
  prior on the centre sample).

Weights are random, the head and the linear stage too (an untrained hybrid's are zero: its output would be the
prior's and CasADi would drop the network); the cost does not depend on them; the same window every call.

    python benchmarks/bench_export.py [--repeats 7] [--calls 2000] [--hidden 64] [--out DIR] [--isa 1|2|3]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import torch

from ifl_hybrid.checkpoint import save_checkpoint
from ifl_hybrid.config import RUN_DEFAULTS
from ifl_hybrid.control.c_build import compile_c
from ifl_hybrid.control.export import C_NAME, IDM_CFLAGS, JAC_CFLAGS, export_c, export_onnx, generate_c, idm_function
from ifl_hybrid.control.gru_kernel import KERNEL_CFLAGS, KERNEL_NAME
from ifl_hybrid.data.windows import DataConfig
from ifl_hybrid.models import HybridModel, ModelConfig, build_model, paper_scaling, window_features
from ifl_hybrid.robot import RobotSpec, load_arm

C_LOOP = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef long long ci;
typedef int (*fn_t)(const double**, double**, ci*, double*, int);
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
int main(int argc, char** argv) {   /* LIB NAME CALLS REPEATS: us per call of NAME, one line a repeat */
  void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  char s[256];
  fn_t f = (fn_t)dlsym(lib, argv[2]);
  snprintf(s, sizeof s, "%s_work", argv[2]);
  int (*work)(ci*, ci*, ci*, ci*) = (int (*)(ci*, ci*, ci*, ci*))dlsym(lib, s);
  ci na = 8, nr = 8, niw = 0, nw = 0;
  if (work) work(&na, &nr, &niw, &nw);
  int calls = atoi(argv[3]), repeats = atoi(argv[4]);
  const double** arg = calloc(na + 8, sizeof(double*));
  double** res = calloc(nr + 8, sizeof(double*));
  ci* iw = calloc(niw + 1, sizeof(ci));
  double* w = calloc(nw + 1, sizeof(double));
  for (int i = 0; i < 8; ++i) {
    double* a = malloc(100000 * sizeof(double));
    for (int k = 0; k < 100000; ++k) a[k] = 0.01 * (k % 13) - 0.05 + 0.002 * i;
    arg[i] = a;
    res[i] = malloc(100000 * sizeof(double));
  }
  for (int k = 0; k < calls / 10 + 1; ++k) f(arg, res, iw, w, 0);
  for (int r = 0; r < repeats; ++r) {
    double t0 = now();
    for (int k = 0; k < calls; ++k) f(arg, res, iw, w, 0);
    printf("%.4f\n", 1e6 * (now() - t0) / calls);
  }
  return 0;
}
"""

C_PEAK = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
/* float32 FMA peak: 16 independent accumulators of LANES floats, a * c + b in registers */
#define PEAK(NAME, LANES, ATTR) \
  typedef float v_##NAME __attribute__((vector_size(LANES * 4))); \
  ATTR __attribute__((noinline)) static double NAME(long n) { \
    v_##NAME a[16], b = (v_##NAME){0} + 1e-3f, c = (v_##NAME){0} + 0.999f; \
    for (int i = 0; i < 16; ++i) a[i] = (v_##NAME){0} + i * 1e-3f; \
    double t0 = now(); \
    for (long k = 0; k < n; ++k) { _Pragma("GCC unroll 16") for (int i = 0; i < 16; ++i) a[i] = a[i] * c + b; } \
    double t = now() - t0; \
    volatile float sink = 0; for (int i = 0; i < 16; ++i) sink += a[i][0]; \
    return 2.0 * 16 * LANES * n / t / 1e9; }
/* read rate of a working set of `bytes` (the recurrent weights), vector loads summed into 8 accumulators */
#define STREAM(NAME, T, LANES, ATTR) \
  ATTR __attribute__((noinline)) static double NAME(const float* x, long nf, long reps) { \
    v_##T s[8]; for (int i = 0; i < 8; ++i) s[i] = (v_##T){0}; \
    double t0 = now(); \
    for (long r = 0; r < reps; ++r) for (long k = 0; k < nf; k += 8 * LANES) { \
      _Pragma("GCC unroll 8") for (int i = 0; i < 8; ++i) s[i] += *(const v_##T*)(x + k + i * LANES); } \
    double t = now() - t0; \
    volatile float sink = 0; for (int i = 0; i < 8; ++i) sink += s[i][0]; \
    return 4.0 * nf * reps / t / 1e9; }
#if defined(__x86_64__)
PEAK(peak16, 16, __attribute__((target("avx512f"))))
PEAK(peak8, 8, __attribute__((target("avx2,fma"))))
STREAM(peak16s, peak16, 16, __attribute__((target("avx512f"))))
STREAM(peak8s, peak8, 8, __attribute__((target("avx2,fma"))))
#endif
PEAK(peak4, 4, )
STREAM(peak4s, peak4, 4, )
int main(int argc, char** argv) {   /* BYTES REPEATS [LANES]: lanes, then per repeat GFLOP/s and GB/s */
  long nf = atol(argv[1]) / 4; int repeats = atoi(argv[2]);
  float* x = aligned_alloc(64, (nf + 256) * 4);
  for (long k = 0; k < nf + 256; ++k) x[k] = 1e-3f * (k % 7);
  int lanes = argc > 3 ? atoi(argv[3]) : 0;   /* forced, or the widest the CPU has */
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (!lanes)
  lanes = __builtin_cpu_supports("avx512f") ? 16
          : (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) ? 8 : 4;
#else
  lanes = 4;
#endif
  printf("%d\n", lanes);
  for (int r = 0; r < repeats; ++r) {
    double p, s;
#if defined(__x86_64__)
    if (lanes == 16) { p = peak16(20000000); s = peak16s(x, nf, 3000000000L / nf / 4); }
    else if (lanes == 8) { p = peak8(40000000); s = peak8s(x, nf, 3000000000L / nf / 4); }
    else
#endif
    { p = peak4(80000000); s = peak4s(x, nf, 3000000000L / nf / 4); }
    printf("%.2f %.2f\n", p, s);
  }
  return 0;
}
"""


def per_call(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median process CPU us per call of ``fn``."""
    cpu = []
    for _ in range(repeats):
        c0 = time.process_time()
        for _ in range(calls):
            fn()
        cpu.append((time.process_time() - c0) / calls * 1e6)
    return statistics.median(cpu)


def c_loop(loop: Path, lib: Path, name: str, calls: int, repeats: int) -> float:
    """Median thread CPU us per call of ``name`` in ``lib``, from the C loop."""
    out = subprocess.run([str(loop), str(lib), name, str(calls), str(repeats)], check=True, capture_output=True,
                         text=True).stdout.split()
    return statistics.median(float(x) for x in out)


def work(net) -> tuple[int, int]:
    """(multiply-adds, gate transcendentals) of one call of the network (module docstring)."""
    F, H, n, S = net.n_features, net.hidden, net.n_outputs, net.half_window + 1
    macs = 2 * (S * 3 * H * F + (S - 1) * 3 * H * H) + 2 * H * n
    return macs, 2 * S * 3 * H


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--hidden", type=int, default=64)
    ap.add_argument("--out", help="folder for the exports (default: a temporary folder)")
    ap.add_argument("--isa", type=int, choices=(1, 2, 3), help="force the kernel's vector path (1 generic, 2 AVX2, "
                    "3 AVX-512; built with -DIFL_GRU_ISA) and the peak's vector width with it (default: the CPU's)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    arm = load_arm("baxter", side="left")
    cfg = ModelConfig(**{**RUN_DEFAULTS["model"], "hidden": args.hidden})   # the default hybrid (stage, history)
    model = build_model(cfg, paper_scaling(arm), seed=0).eval()
    assert isinstance(model, HybridModel)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():   # a trained model's shape: an untrained hybrid's head and stage are zero (its output
        model.net.head.weight.uniform_(-0.25, 0.25, generator=gen)   # would be the prior's, and CasADi's
        model.net.head.bias.uniform_(-0.25, 0.25, generator=gen)     # export would skip the network)
        if model.config.linear_stage:
            model.stage_coef.normal_(0.0, 1e-2, generator=gen)
            model.stage_scale.fill_(0.3)
    prior = model.make_prior(arm)
    assert prior is not None
    n, L, h, net = arm.n, model.window, model.window // 2, model.net
    rng = np.random.default_rng(0)
    Q = rng.uniform(arm.q_lower, arm.q_upper, (L, n)) * 0.5
    DQ = rng.normal(size=(L, n)) * 0.5
    macs, gates = work(net)
    calls, reps = args.calls, args.repeats

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        run = save_checkpoint(out / "run", model, robot=RobotSpec(), data=DataConfig())
        t0 = time.perf_counter()
        meta = export_c(run, out / "kernel")
        export_s = time.perf_counter() - t0
        if args.isa:        # the exported sources again, the kernel's path forced
            d = out / "kernel"
            compile_c([(d / f"{C_NAME}.c", IDM_CFLAGS), (d / f"{C_NAME}_jac.c", JAC_CFLAGS),
                       (d / f"{KERNEL_NAME}.c", (*KERNEL_CFLAGS, f"-DIFL_GRU_ISA={args.isa}"))],
                      d / f"lib{C_NAME}.so")
            assert meta["kernel"]["name"] == KERNEL_NAME
        export_c(run, out / "native", cflags=("-O3", "-march=native"))
        t0 = time.perf_counter()
        cg = out / "casadi"
        f_mx = idm_function(model, prior, None, 100.0)
        c, _ = generate_c(f_mx, cg, C_NAME)
        compile_c([(c, ("-O2",))], cg / f"lib{C_NAME}.so")
        casadi_s = time.perf_counter() - t0
        (out / "loop.c").write_text(C_LOOP)
        (out / "peak.c").write_text(C_PEAK)
        for prog in ("loop", "peak"):
            subprocess.run(["gcc", "-O2", "-o", prog, f"{prog}.c", "-ldl"], cwd=out, check=True)
        lib = out / "kernel" / f"lib{C_NAME}.so"
        rec_bytes = 2 * args.hidden * 3 * (-(-args.hidden // 16) * 16) * 4   # both directions' W_hh, padded
        lanes_arg = [str({1: 4, 2: 8, 3: 16}[args.isa])] if args.isa else []
        peak_out = subprocess.run([str(out / "peak"), str(rec_bytes), str(reps), *lanes_arg], check=True,
                                  capture_output=True, text=True).stdout.split()
        lanes = int(peak_out[0])
        peak = statistics.median(float(x) for x in peak_out[1::2])
        stream = statistics.median(float(x) for x in peak_out[2::2])
        us = {"idm": c_loop(out / "loop", lib, "idm", calls, reps),
              "jac_idm": c_loop(out / "loop", lib, "jac_idm", max(1, calls // 10), reps),
              "kernel": c_loop(out / "loop", lib, KERNEL_NAME, calls, reps),
              "jac_kernel": c_loop(out / "loop", lib, f"jac_{KERNEL_NAME}", max(1, calls // 10), reps),
              "native": c_loop(out / "loop", out / "native" / f"lib{C_NAME}.so", "idm", calls, reps),
              "casadi": c_loop(out / "loop", cg / f"lib{C_NAME}.so", "idm", max(1, calls // 10), reps)}
        ext = ca.external("idm", str(lib))
        ext_us = per_call(lambda: ext(Q.T, DQ.T), calls // 4, reps)
        tau_k = np.asarray(ext(Q.T, DQ.T)).ravel()
        tau_mx = np.asarray(f_mx(Q.T, DQ.T)).ravel()
        try:
            import onnxruntime as ort

            export_onnx(run, out / "onnx")
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = opts.inter_op_num_threads = 1
            sess = ort.InferenceSession(str(out / "onnx" / "residual.onnx"), opts, providers=["CPUExecutionProvider"])
            feed = {"q": Q[None].astype(np.float32), "dq": DQ[None].astype(np.float32)}
            onnx_us = per_call(lambda: sess.run(None, feed), calls // 4, reps)
        except ImportError:
            onnx_us = float("nan")

    s = model.scaling
    ddq = np.zeros((1, n))       # the torch path's prior needs ddq: the estimate's cost is not counted there
    r_max = torch.as_tensor(s.residual_max(), dtype=torch.float32)

    def torch_call() -> np.ndarray:
        x = window_features(torch.as_tensor(s.scale_inputs(Q, DQ)[None]), model.config.network_history_gain)
        with torch.no_grad():
            o = model.net(x)[0] * r_max
        return prior.torque(Q[h:h + 1], DQ[h:h + 1], ddq)[0] + o.double().numpy()

    torch_us = per_call(torch_call, max(1, calls // 20), reps)
    floor = 2 * macs / (peak * 1e3)                                  # us
    stream_us = (net.half_window) * rec_bytes / (stream * 1e3)     # every recurrent step reads its weights once

    print(f"Baxter hybrid (nominal prior + s1 spring, linear stage, {args.hidden}-unit BRNN, {net.n_features} "
          f"inputs a step), one {L}-sample window per call; "
          f"{platform.processor() or platform.machine()}, {lanes} float32 lanes; median of {reps} repeats")
    print(f"model work per call: {macs:,} multiply-adds = {2 * macs / 1e6:.3f} MFLOP, {gates:,} gate "
          "transcendentals (+ RNEA, ddq filter)")
    print(f"float32 FMA peak measured here: {peak:.1f} GFLOP/s -> floor {floor:.1f} us per call")
    print(f"recurrent weights ({rec_bytes // 1024} KB) read at {stream:.0f} GB/s -> {stream_us:.1f} us per call "
          "for the recurrent steps to read them once")
    print(f"{'one call of':<64} {'CPU us':>9} {'/ floor':>8}")
    rows = [("idm as exported (default flags, float32 kernel), C loop", us["idm"]),
            ("jac_idm as exported, C loop", us["jac_idm"]),
            ("  the kernel alone (the network), C loop", us["kernel"]),
            ("  its Jacobian jac_ifl_hybrid_gru, C loop", us["jac_kernel"]),
            ("  idm exported with --cflags '-O3 -march=native', C loop", us["native"]),
            ("idm through casadi.external from Python", ext_us),
            ("today's CasADi-only idm (export --no-kernel, -O2), C loop", us["casadi"]),
            ("onnxruntime, one thread (the residual only)", onnx_us),
            ("torch model (net float32 + Pinocchio prior)", torch_us)]
    for name, v in rows:
        print(f"{name:<64} {v:>9.1f} {v / floor:>8.2f}")
    print(f"{'jac_idm / idm':<64} {us['jac_idm'] / us['idm']:>9.2f}")
    print(f"{'CasADi-only idm / idm':<64} {us['casadi'] / us['idm']:>9.2f}")
    print(f"{'export --format c (s, wall, both idm and jac_idm compiled)':<64} {export_s:>9.1f}")
    print(f"{'CasADi-only idm generate + compile (s, wall)':<64} {casadi_s:>9.1f}")
    print(f"{'max |idm (float32 kernel) - idm (float64 MX)| (N m)':<64} {np.abs(tau_k - tau_mx).max():>9.1e}")


if __name__ == "__main__":
    main()
