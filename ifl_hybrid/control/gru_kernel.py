"""A generated C kernel of one checkpoint's BRNN network, called from CasADi as an external, and its Jacobian.

``kernel_source(net, name)`` writes, from the weights of a ``BRNN`` (models/brnn.py), one self-contained C
file with CasADi's external-function interface (``casadi.external(name, lib)``):

    name(X) -> y
        X: (F, L) the network's input features of one window, exactly what ``model.net`` reads per
           window (column k = sample k; F and L from the checkpoint), double
        y: (n_out, 1) the network's raw output (before the model's decode), double
    jac_name(X, y) -> dy/dX   (n_out, F L), columns in vec (column-major) order of X; y is not read

Inside, in float32 (``-DIFL_GRU_DOUBLE``: float64, for checks): GRU "forward" over columns 0 .. h,
GRU "backward" over columns L-1 .. h (h = L // 2), torch.nn.GRU's equations, then the linear head.
Each gate block is padded to HP (a multiple of 16) rows, the weights are static const arrays packed
for the products (forward: W[k][3 HP], one contiguous column per input; the Jacobian's transposes:
W^T[j][HP]); every product is a register tile of explicit vectors (GCC/Clang vector extensions, the
tiles written out here so that the accumulators stay in registers): the input projections of all
steps, then per step the recurrent product and the gates (a vectorised polynomial exp: no libm).
The step with h = 0 skips its recurrent product. One direction runs all its steps, then the other,
and the recurrent product runs over the weights forwards and backwards on alternate steps: at H = 64
a direction's recurrent weights (48 KB) are more than L1, so every step reads them from L2 (the
bound on this kernel's speed on an AVX-512 core, docs/export.md), the alternation re-reading first
what the previous step left in L1.

``jac_name`` runs the forward pass keeping every step's gates, then one reverse sweep for all n_out
outputs together (small matrix products, outputs in chunks), exact to rounding.

Three variants of the code are compiled from the same text: AVX-512 (16 lanes), AVX2 + FMA (8
lanes), and a generic one (4 lanes, SSE2 on x86-64, NEON on aarch64, any GCC/Clang target); on
x86-64 the first call picks the best one the CPU has (``__builtin_cpu_supports``);
``-DIFL_GRU_ISA=1|2|3`` forces generic / AVX2 / AVX-512 (tests run each path). Nothing but a C
compiler is needed (no libm, no BLAS): ``gcc -O2 -fPIC -shared`` builds it on any target.

``build_kernel(net, folder)`` writes and compiles it; ``kernel_function(lib)`` loads it as a
``casadi.Function`` (the Jacobian comes with it: CasADi's generated code for a Jacobian calls
``jac_name``).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ifl_hybrid.control.c_build import compile_c
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.brnn import BRNN

KERNEL_NAME = "ifl_hybrid_gru"
"""Name of the kernel's function (and stem of its files): ``ifl_hybrid_gru``, ``jac_ifl_hybrid_gru``."""
KERNEL_CFLAGS = ("-O2",)
"""The kernel's code is explicit vectors, unrolled here: -O2 is enough, -O3 changes nothing measurable."""
PAD = 16
"""Rows of each gate block, features and outputs are padded to a multiple of this (the widest vector)."""


@dataclass(frozen=True)
class Isa:
    """One compiled variant: ``lanes`` elements per vector, at most ``acc`` accumulator vectors per tile,
    ``chunk`` outputs per reverse-sweep tile; ``target`` the function attribute, ``guard`` its #if."""

    suffix: str
    level: int
    lanes: int
    acc: int
    chunk: int
    target: str
    guard: str


ISAS = (
    Isa("generic", 1, 4, 8, 4, "", "1"),
    Isa("avx2", 2, 8, 8, 4, '__attribute__((target("avx2,fma")))', "IFL_GRU_X86"),
    Isa("avx512", 3, 16, 24, 8, '__attribute__((target("avx512f,avx2,fma")))', "IFL_GRU_X86"),
)


def _pad(n: int) -> int:
    return -(-n // PAD) * PAD


def _tiles(nvec: int, most: int) -> list[tuple[int, int]]:
    """``nvec`` vectors split into near-equal tiles of at most ``most``: (first vector, vectors) each."""
    nt = -(-nvec // most)
    sizes = [nvec // nt + (1 if i < nvec % nt else 0) for i in range(nt)]
    return [(sum(sizes[:i]), s) for i, s in enumerate(sizes)]


def _braces(a: np.ndarray) -> str:
    if a.ndim == 1:
        return "{" + ",".join(f"{v!r}" for v in a.tolist()) + "}"
    return "{" + ",\n".join(_braces(b) for b in a) + "}"


def _array(name: str, a: np.ndarray) -> str:
    """A static const array of the exact values (float64 repr: rounded to float32 by the compiler)."""
    dims = "".join(f"[{d}]" for d in a.shape)
    return f"static const kreal {name}{dims} __attribute__((aligned(64))) = {_braces(np.asarray(a, float))};\n"


def _tile_fn(isa: Isa, na: int, nb: int, rev: bool = False) -> str:
    """C[o][a] = C0[o][a] + sum_k A[k][a] B[o][k] for ``na`` vectors a and ``nb`` columns o, in registers;
    ``rev``: k from K - 1 down to 0 (the recurrent product's every other step, see ``_product``)."""
    s = isa.suffix
    acc = [[f"c{a}_{o}" for o in range(nb)] for a in range(na)]
    lines = [f"static inline {isa.target} void tile_{s}_{na}_{nb}{'r' if rev else ''}(const kreal* A, long lda, "
             "const kreal* B, long ldb, long K, const kreal* C0, kreal* C, long ldc) {"]
    for a in range(na):
        for o in range(nb):
            lines.append(f"  v_{s} {acc[a][o]} = *(const v_{s}*)(C0 + {o} * ldc + {a * isa.lanes});")
    lines.append("  for (long k = K - 1; k >= 0; --k) {" if rev else "  for (long k = 0; k < K; ++k) {")
    lines.append("    const kreal* ak = A + k * lda;")
    for a in range(na):
        lines.append(f"    v_{s} w{a} = *(const v_{s}*)(ak + {a * isa.lanes});")
    for o in range(nb):
        lines.append(f"    {{ kreal b = B[{o} * ldb + k];")
        lines.append("      " + " ".join(f"{acc[a][o]} += w{a} * b;" for a in range(na)) + " }")
    lines.append("  }")
    for a in range(na):
        for o in range(nb):
            lines.append(f"  *(v_{s}*)(C + {o} * ldc + {a * isa.lanes}) = {acc[a][o]};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _product(isa: Isa, fns: set[tuple[int, int, bool]], rows: int, nb: int, a: str, lda: str, b: str, ldb: str,
             k: str, c: str, ldc: str, indent: str = "  ", rev: bool = False, c0: str | None = None) -> str:
    """Calls of tile functions for C[o][0:rows] = C0 + A^T B over ``nb`` columns (rows: a multiple of lanes;
    C0: ``c0``, default C itself).

    ``rev``: the tiles in reverse order, each over k backwards: the weights read last by the forward order
    are read first, while they are still in L1 (the recurrent weights, 48 KB a direction at H = 64, are
    more than L1 holds; alternating the order halves what each step reads from L2)."""
    most_b = min(nb, isa.chunk)
    out = []
    for o0, ob in _tiles(nb, most_b):
        for v0, nv in _tiles(rows // isa.lanes, max(1, isa.acc // ob))[::-1 if rev else 1]:
            fns.add((nv, ob, rev))
            e = v0 * isa.lanes
            out.append(f"{indent}tile_{isa.suffix}_{nv}_{ob}{'r' if rev else ''}({a} + {e}, {lda}, "
                       f"{b} + {o0} * ({ldb}), {ldb}, {k}, {c0 or c} + {o0} * ({ldc}) + {e}, "
                       f"{c} + {o0} * ({ldc}) + {e}, {ldc});")
    return "\n".join(out) + "\n"


_ISA_TYPES = r"""
typedef kreal v_@S __attribute__((vector_size(@L * sizeof(kreal)), aligned(sizeof(kreal))));
typedef kint vi_@S __attribute__((vector_size(@L * sizeof(kreal)), aligned(sizeof(kreal))));
"""

_ISA_BODY = r"""
static inline @T v_@S exp_@S(v_@S x) {
  /* e^x = 2^n p(r), n = round(x / ln 2), r = x - n ln 2 (two-part ln 2), p the Taylor series of
     degree EXP_DEGREE (error below the type's rounding on |r| <= ln 2 / 2); x clamped to the range */
  v_@S lo = (v_@S){0} + (kreal)EXP_LO, hi = (v_@S){0} + (kreal)EXP_HI, magic = (v_@S){0} + (kreal)EXP_MAGIC;
  vi_@S m = (vi_@S)(x < lo);
  x = (v_@S)(((vi_@S)x & ~m) | ((vi_@S)lo & m));
  m = (vi_@S)(x > hi);
  x = (v_@S)(((vi_@S)x & ~m) | ((vi_@S)hi & m));
  v_@S t = x * (kreal)1.4426950408889634 + magic;
  v_@S n = t - magic;
  vi_@S ni = (vi_@S)t - (vi_@S)magic;
  v_@S r = x - n * (kreal)LN2_HI - n * (kreal)LN2_LO;
  v_@S p = (v_@S){0} + (kreal)EXP_C[0];
#pragma GCC unroll 16
  for (int i = 1; i <= EXP_DEGREE; ++i) p = p * r + (kreal)EXP_C[i];
  vi_@S e = (ni + EXP_BIAS) << EXP_SHIFT;
  return p * (v_@S)e;
}

/* Per step: the recurrent product acc = [0; 0; b_hn] + W_hh h (skipped at h = 0), then the gates
   r, z, n and h' = n + z (h - n); ``keep`` (5 HP: h, r, z, n, W_hn h + b_hn) for the reverse sweep. */
static inline @T void step_@S(int d, const kreal* gi, kreal* h, int t, kreal* keep) {
  kreal accb[GP] __attribute__((aligned(64)));
  const kreal* acc = t ? accb : ACC0[d];
  if (t % 2) {
@REC  } else if (t) {
@RREC  }
  for (int i = 0; i < HP; i += @L) {
    v_@S hv = *(v_@S*)(h + i);
    v_@S r = 1 / (1 + exp_@S(-(*(const v_@S*)(gi + i) + *(const v_@S*)(acc + i))));
    v_@S z = 1 / (1 + exp_@S(-(*(const v_@S*)(gi + HP + i) + *(const v_@S*)(acc + HP + i))));
    v_@S ghn = *(const v_@S*)(acc + 2 * HP + i);
    v_@S n = 2 / (1 + exp_@S(-2 * (*(const v_@S*)(gi + 2 * HP + i) + r * ghn))) - 1;
    if (keep) {
      *(v_@S*)(keep + i) = hv; *(v_@S*)(keep + HP + i) = r; *(v_@S*)(keep + 2 * HP + i) = z;
      *(v_@S*)(keep + 3 * HP + i) = n; *(v_@S*)(keep + 4 * HP + i) = ghn;
    }
    *(v_@S*)(h + i) = n + z * (hv - n);
  }
}

/* The whole network: features X (F, L) column-major -> hcat (2 HP) and out (NO);
   keep: NULL, or (2, S, 5 HP) gates of every step. */
static @T void net_@S(const casadi_real* X, kreal* hcat, kreal* out, kreal* keep) {
  kreal xs[2][S][FP] __attribute__((aligned(64)));
  kreal gi[2][S][GP] __attribute__((aligned(64)));
  memset(xs, 0, sizeof(xs));
  for (int t = 0; t < S; ++t)
    for (int f = 0; f < F; ++f) {
      xs[0][t][f] = (kreal)X[f + F * t];
      xs[1][t][f] = (kreal)X[f + F * (L - 1 - t)];
    }
  for (int d = 0; d < 2; ++d)
    for (int t = 0; t < S; ++t) {
@INP    }
  memset(hcat, 0, 2 * HP * sizeof(kreal));
  for (int d = 0; d < 2; ++d)       /* one direction, then the other: its weights stay the ones in L1 */
    for (int t = 0; t < S; ++t)
      step_@S(d, gi[d][t], hcat + d * HP, t, keep ? keep + (d * S + t) * 5 * HP : 0);
  kreal o[2][NOP] __attribute__((aligned(64)));
  memset(o, 0, sizeof(o));
@HEAD  for (int i = 0; i < NO; ++i) out[i] = BO[i] + o[0][i] + o[1][i];
}

static @T void fwd_@S(const casadi_real* X, casadi_real* y) {
  kreal hcat[2 * HP] __attribute__((aligned(64))), out[NO];
  net_@S(X, hcat, out, 0);
  for (int i = 0; i < NO; ++i) y[i] = out[i];
}

/* d out / d X (NO, F L) column-major: the forward pass keeping the gates, then for every chunk of
   outputs the reverse sweep of both directions, dh (chunk, HP) per direction. */
static @T void jac_@S(const casadi_real* X, casadi_real* J) {
  kreal keep[2 * S * 5 * HP] __attribute__((aligned(64)));
  kreal hcat[2 * HP] __attribute__((aligned(64))), out[NO];
  kreal dh[NO][HP] __attribute__((aligned(64))), dgi[NO][GP] __attribute__((aligned(64)));
  kreal dgh[NO][GP] __attribute__((aligned(64))), dx[NO][FP] __attribute__((aligned(64)));
  net_@S(X, hcat, out, keep);
  memset(J, 0, sizeof(casadi_real) * NO * F * L);
  for (int d = 0; d < 2; ++d) {
    for (int o = 0; o < NO; ++o) memcpy(dh[o], WO[o] + d * HP, sizeof(dh[o]));
    for (int t = S - 1; t >= 0; --t) {
      const kreal* k = keep + (d * S + t) * 5 * HP;
      for (int o = 0; o < NO; ++o)
        for (int i = 0; i < HP; i += @L) {
          v_@S g = *(v_@S*)(dh[o] + i), hv = *(const v_@S*)(k + i), r = *(const v_@S*)(k + HP + i);
          v_@S z = *(const v_@S*)(k + 2 * HP + i), n = *(const v_@S*)(k + 3 * HP + i);
          v_@S ghn = *(const v_@S*)(k + 4 * HP + i);
          v_@S dan = g * (1 - z) * (1 - n * n), daz = g * (hv - n) * z * (1 - z);
          v_@S dar = dan * ghn * r * (1 - r);
          *(v_@S*)(dgi[o] + i) = dar; *(v_@S*)(dgi[o] + HP + i) = daz; *(v_@S*)(dgi[o] + 2 * HP + i) = dan;
          *(v_@S*)(dgh[o] + i) = dar; *(v_@S*)(dgh[o] + HP + i) = daz;
          *(v_@S*)(dgh[o] + 2 * HP + i) = dan * r;
          *(v_@S*)(dh[o] + i) = g * z;
        }
      memset(dx, 0, sizeof(dx));
@DX      int col = d ? L - 1 - t : t;
      for (int o = 0; o < NO; ++o)
        for (int f = 0; f < F; ++f) J[o + NO * (f + F * col)] += dx[o][f];
      if (t) {
@DH      }
    }
  }
}
"""


def kernel_source(net: BRNN, name: str = KERNEL_NAME) -> str:
    """The C text of ``net``'s kernel ``name`` and ``jac_name`` (module docstring), weights as they are."""
    if not name.isidentifier():
        raise ConfigError(f"kernel name must be a C identifier, got {name!r}")
    F, H, NO, L = net.n_features, net.hidden, net.n_outputs, net.window
    S = net.half_window + 1
    HP, FP, NOP = _pad(H), _pad(F), _pad(NO)
    GP = 3 * HP

    def w(t) -> np.ndarray:
        return t.detach().double().cpu().numpy()

    w_ih, w_hh, b_ih, b_hh = (w(p) for p in (net.weight_ih, net.weight_hh, net.bias_ih, net.bias_hh))
    rows = np.concatenate([np.arange(g * HP, g * HP + H) for g in range(3)])   # torch row -> padded row
    WI, WH = np.zeros((2, F, GP)), np.zeros((2, H, GP))
    WIT, WHT = np.zeros((2, GP, FP)), np.zeros((2, GP, HP))
    BI, ACC0 = np.zeros((2, GP)), np.zeros((2, GP))
    for d in range(2):
        WI[d][:, rows], WH[d][:, rows] = w_ih[d].T, w_hh[d].T
        WIT[d][rows, :F], WHT[d][rows, :H] = w_ih[d], w_hh[d]
        BI[d][rows] = b_ih[d] + np.concatenate([b_hh[d][:2 * H], np.zeros(H)])   # b_hr, b_hz folded in
        ACC0[d][rows[2 * H:]] = b_hh[d][2 * H:]                                     # b_hn stays inside r * (.)
    head = w(net.head.weight)
    WO, WOT = np.zeros((NO, 2 * HP)), np.zeros((2 * HP, NOP))
    for d in range(2):
        WO[:, d * HP: d * HP + H] = head[:, d * H:(d + 1) * H]
    WOT[:, :NO] = WO.T
    parts = [f"/* {name}: generated by ifl_hybrid.control.gru_kernel (module docstring there).\n"
             f"   BiGRU F = {F} features, H = {H} units, window L = {L} (S = {S} steps per direction), "
             f"{NO} outputs. */\n", _PRELUDE,
             f"enum {{ F = {F}, H = {H}, L = {L}, S = {S}, NO = {NO}, HP = {HP}, FP = {FP}, NOP = {NOP}, "
             f"GP = {GP} }};\n"]
    for nm, a in (("WI", WI), ("WH", WH), ("WIT", WIT), ("WHT", WHT), ("BI", BI), ("ACC0", ACC0), ("WO", WO),
                  ("WOT", WOT), ("BO", w(net.head.bias))):
        parts.append(_array(nm, a))
    for isa in ISAS:
        fns: set[tuple[int, int, bool]] = set()
        body = (_ISA_BODY.replace("@REC", _product(isa, fns, GP, 1, "WH[d][0]", "GP", "h", "0", "H", "accb", "0",
                                                   "    ", c0="ACC0[d]"))
                .replace("@RREC", _product(isa, fns, GP, 1, "WH[d][0]", "GP", "h", "0", "H", "accb", "0", "    ", True,
                                           "ACC0[d]"))
                .replace("@INP", _product(isa, fns, GP, 1, "WI[d][0]", "GP", "xs[d][t]", "0", "F", "gi[d][t]",
                                          "0", "      ", c0="BI[d]"))
                .replace("@HEAD", "".join(_product(isa, fns, NOP, 1, f"WOT[{d * HP}]", "NOP", f"hcat + {d * HP}",
                                                   "0", "H", f"o[{d}]", "0") for d in range(2)))
                .replace("@DX", _product(isa, fns, FP, NO, "WIT[d][0]", "FP", "dgi[0]", "GP", "GP", "dx[0]", "FP",
                                         "      "))
                .replace("@DH", _product(isa, fns, HP, NO, "WHT[d][0]", "HP", "dgh[0]", "GP", "GP", "dh[0]", "HP",
                                         "        "))
                .replace("@S", isa.suffix).replace("@L", str(isa.lanes)).replace("@T", isa.target))
        tiles = "".join(_tile_fn(isa, na, nb, rev) for na, nb, rev in sorted(fns))
        types = _ISA_TYPES.replace("@S", isa.suffix).replace("@L", str(isa.lanes))
        parts.append(f"#if {isa.guard}\n{types}{tiles}{body}#endif\n")
    entries = "".join(_ENTRY.replace("@E", e).replace("@K", k) for e, k in ((name, "fwd"), (f"jac_{name}", "jac")))
    parts.append(_INTERFACE.replace("@ENTRIES", entries).replace("@NO", str(NO)).replace("@FL", str(F * L))
                 .replace("@F", str(F)).replace("@L", str(L)).replace("@N", name))
    return "".join(parts)


_PRELUDE = r"""#include <string.h>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"   /* static inline vector functions: no ABI crosses a file */
#endif
#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define IFL_GRU_X86 1
#else
#define IFL_GRU_X86 0
#endif
#ifdef IFL_GRU_DOUBLE
typedef double kreal;
typedef long long kint;
#define EXP_LO -708.0
#define EXP_HI 709.0
#define EXP_MAGIC 6755399441055744.0
#define EXP_BIAS 1023
#define EXP_SHIFT 52
#define EXP_DEGREE 13
#else
typedef float kreal;
typedef int kint;
#define EXP_LO -87.0
#define EXP_HI 88.0
#define EXP_MAGIC 12582912.0
#define EXP_BIAS 127
#define EXP_SHIFT 23
#define EXP_DEGREE 7
#endif
#define LN2_HI 0.693145751953125
#define LN2_LO 1.428606820309417232e-06
/* 1/k!, highest degree first, from EXP_DEGREE (13 or 7) down to 0 */
static const double EXP_C_ALL[14] = {1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0,
  1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0};
#define EXP_C (EXP_C_ALL + 13 - EXP_DEGREE)
"""

_ENTRY = r"""IFL_GRU_EXPORT int @E(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
                   int mem) {
  (void)iw; (void)w; (void)mem;
  const casadi_real* x = arg[0] ? arg[0] : x_zero;
  if (!res[0]) return 0;
  switch (ifl_gru_isa()) {
#if IFL_GRU_X86
  case 3: @K_avx512(x, res[0]); break;
  case 2: @K_avx2(x, res[0]); break;
#endif
  default: @K_generic(x, res[0]);
  }
  return 0;
}
"""
"""One entry point (the kernel @E = name, or jac_name) calling the variant @K (fwd or jac) the CPU runs."""

_INTERFACE = r"""
static int ifl_gru_isa(void) {
#if defined(IFL_GRU_ISA)
  return IFL_GRU_ISA;
#elif IFL_GRU_X86
  static int isa = 0;
  if (!isa) {
    __builtin_cpu_init();
    isa = __builtin_cpu_supports("avx512f") ? 3
          : (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) ? 2 : 1;
  }
  return isa;
#else
  return 1;
#endif
}

/* CasADi's external-function interface (casadi.external): @N(X) -> y, jac_@N(X, y) -> dy/dX */
#ifdef _WIN32
#define IFL_GRU_EXPORT __declspec(dllexport)
#else
#define IFL_GRU_EXPORT __attribute__((visibility("default")))
#endif
static const casadi_int sp_x[3] = {@F, @L, 1}, sp_y[3] = {@NO, 1, 1}, sp_y0[4] = {@NO, 1, 0, 0};
static const casadi_int sp_j[3] = {@NO, @FL, 1};
static const casadi_real x_zero[@FL];  /* a NULL argument is zeros (CasADi's convention) */

@ENTRIESIFL_GRU_EXPORT int @N_isa(void) { return ifl_gru_isa(); }
IFL_GRU_EXPORT casadi_int @N_n_in(void) { return 1; }
IFL_GRU_EXPORT casadi_int @N_n_out(void) { return 1; }
IFL_GRU_EXPORT const casadi_int* @N_sparsity_in(casadi_int i) { return i == 0 ? sp_x : 0; }
IFL_GRU_EXPORT const casadi_int* @N_sparsity_out(casadi_int i) { return i == 0 ? sp_y : 0; }
IFL_GRU_EXPORT casadi_int jac_@N_n_in(void) { return 2; }
IFL_GRU_EXPORT casadi_int jac_@N_n_out(void) { return 1; }
IFL_GRU_EXPORT const casadi_int* jac_@N_sparsity_in(casadi_int i) { return i == 0 ? sp_x : i == 1 ? sp_y0 : 0; }
IFL_GRU_EXPORT const casadi_int* jac_@N_sparsity_out(casadi_int i) { return i == 0 ? sp_j : 0; }
IFL_GRU_EXPORT int @N_checkout(void) { return 0; }
IFL_GRU_EXPORT void @N_release(int mem) { (void)mem; }
IFL_GRU_EXPORT void @N_incref(void) {}
IFL_GRU_EXPORT void @N_decref(void) {}
IFL_GRU_EXPORT int jac_@N_checkout(void) { return 0; }
IFL_GRU_EXPORT void jac_@N_release(int mem) { (void)mem; }
IFL_GRU_EXPORT void jac_@N_incref(void) {}
IFL_GRU_EXPORT void jac_@N_decref(void) {}
"""


def build_kernel(net: BRNN, folder: str | os.PathLike[str], name: str = KERNEL_NAME,
                 cflags: tuple[str, ...] = KERNEL_CFLAGS, compiler: str = "gcc") -> Path:
    """Write ``name.c`` of ``net`` into ``folder`` and compile it into ``libname.so``; returns the library."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    src = d / f"{name}.c"
    src.write_text(kernel_source(net, name))
    lib = d / f"lib{name}.so"
    compile_c([(src, cflags)], lib, compiler)
    return lib


@dataclass
class CompiledKernel:
    """A network's kernel, compiled and loaded: ``function`` X (F, L) -> out (n_out, 1), its Jacobian with it.

    Called as ``kernel(net, X)`` it is a ``casadi_model.Network`` (the network of ``model_function``).
    Attributes: function (casadi.external), library and source paths, shape (F, L), folder (a temporary
    one it owns, removed with it, or None)."""

    function: ca.Function
    library: Path
    source: Path
    shape: tuple[int, int]
    folder: tempfile.TemporaryDirectory | None = field(default=None, repr=False)

    def __call__(self, net: BRNN, X: ca.MX) -> ca.MX:
        """The kernel's output for features ``X`` (F, L) of ``net`` (the one it was built from)."""
        if tuple(X.shape) != self.shape or (net.n_features, net.window) != self.shape:
            raise ConfigError(f"the kernel reads features {self.shape}, got X {tuple(X.shape)} for a network "
                              f"of {net.n_features} features over {net.window} samples")
        return self.function(X)


def compiled_kernel(net: BRNN, folder: str | os.PathLike[str] | None = None, double: bool = False,
                    cflags: tuple[str, ...] = KERNEL_CFLAGS, compiler: str = "gcc") -> CompiledKernel:
    """``net``'s kernel built in ``folder`` (default: a temporary folder the result owns) and loaded;
    ``double``: the float64 build (``-DIFL_GRU_DOUBLE``)."""
    tmp = tempfile.TemporaryDirectory(prefix="ifl_hybrid_gru_") if folder is None else None
    d = Path(tmp.name if tmp is not None else folder)  # type: ignore[arg-type]
    flags = (*cflags, "-DIFL_GRU_DOUBLE") if double else tuple(cflags)
    lib = build_kernel(net, d, KERNEL_NAME, flags, compiler)
    return CompiledKernel(kernel_function(lib), lib, d / f"{KERNEL_NAME}.c", (net.n_features, net.window), tmp)


def kernel_function(lib: str | os.PathLike[str], name: str = KERNEL_NAME) -> ca.Function:
    """The compiled kernel ``name`` in library ``lib`` as a ``casadi.Function`` X (F, L) -> y (n_out, 1)."""
    return ca.external(name, str(lib))


__all__ = ["ISAS", "KERNEL_CFLAGS", "KERNEL_NAME", "CompiledKernel", "Isa", "build_kernel", "compiled_kernel",
           "kernel_function", "kernel_source"]
