// Fused CPU kernels of the BRNN's two GRU directions (ifl_hybrid.models.brnn.BiGRUFunction).
//
// The recurrence of every window is independent of the others, so the batch is cut into
// tiles of kTile rows of one direction and each thread runs a tile through all its steps
// with everything it touches in its own L1/L2 cache: per step, the gate pre-activations of
// a block of kBlock rows are accumulated in registers (input part, input bias, hidden part,
// hidden bias: a small matrix product with the packed weights), then one element-wise pass
// gives the gates, the next hidden state and what the backward pass needs. The backward
// pass runs each tile back through its steps the same way (element-wise local derivatives,
// then dL/dh of the previous step as a register-blocked product with W_hh) and adds the
// tile's weight gradients to per-thread sums while the tile is in cache; the sums are added
// up in a fixed order afterwards. One parallel region per pass: no thread hand-over between
// steps, no per-step buffers.
//
// Vectors are GCC vector extensions of kLanes floats, one register of the best vector unit
// the library is compiled for (-march=native: 16 with AVX-512, 8 with AVX2, 4 otherwise);
// the products run over column chunks of up to 4 vectors x kBlock rows of accumulators, so
// the accumulators, the chunk's weight vectors and a broadcast fit the register file (32
// AVX-512 or 16 AVX2/SSE registers). H (hidden units) must be 16, 32, 64 or 128; the Python
// side uses torch operations otherwise.
//
// Shapes (D directions, S = h + 1 steps, B rows, F1 = inputs + 1, H hidden units):
//   xa (D, S, B, F1)   inputs with a ones column last (it carries the input bias)
//   w_ia (D, F1, 3H)   input weights, input bias as last row, gate columns (n, r, z)
//   w_hh (D, 3H, H)    hidden weights, gate rows (r, z, n); b_hh (D, 3H)
//   hs (D, S+1, B, H)  out: hidden states, hs[:, 0] = 0
//   sv (D, S, B, 4H)   out: per step [r | z | n | gh_n], gh_n = W_hn h + b_hn
// Backward, from dh (D, B, H) = dL/d(last hidden state), per tile and step
//   g (kTile, 4H)      [dL/da_n | dL/da_r | dL/da_z | dL/d gh_n]; columns 0..3H are the
//                      gradient of the input part (n, r, z), H..4H that of the hidden part (r, z, n)
//   returns dw_ia (D, F1, 3H), dw_hh (D, 3H, H), db_hh (D, 3H).

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <tuple>
#include <type_traits>
#include <vector>

namespace {

#if defined(__AVX512F__)
constexpr int kLanes = 16;
constexpr int kChunkMax = 4;  // 6 x 4 accumulators + 4 weight vectors + 1 broadcast of 32 registers
#elif defined(__AVX__)
constexpr int kLanes = 8;
constexpr int kChunkMax = 2;  // 6 x 2 + 2 + 1 of 16 registers
#else
constexpr int kLanes = 4;
constexpr int kChunkMax = 2;
#endif
constexpr int64_t kBlock = 6;  // rows accumulated together
constexpr int64_t kTile = 24;  // rows a thread runs through all steps at once (a multiple of kBlock)

typedef float vec __attribute__((vector_size(4 * kLanes)));
typedef float vecu __attribute__((vector_size(4 * kLanes), aligned(4)));  // unaligned loads and stores

// Vectors per column chunk for H = kLanes x NV: what one accumulate call holds per row.
template <int NV>
constexpr int kChunk = NV < kChunkMax ? NV : kChunkMax;

// An empty asm that makes the compiler hold v in a vector register: the weight vectors are then
// loaded once per k and row block, not folded into every row's multiply-add as a memory operand.
inline void keep_in_register(vec& v) {
#if defined(__x86_64__)
  asm("" : "+v"(v));
#elif defined(__aarch64__)
  asm("" : "+w"(v));
#endif
}

inline vec load(const float* p) { return *reinterpret_cast<const vecu*>(p); }
inline void store(float* p, vec v) { *reinterpret_cast<vecu*>(p) = v; }

// exp(x) for x in [-87, 88] (clamped), float32, relative error ~2e-7: 2^k exp(r), |r| <= ln2 / 2,
// a degree-7 polynomial for exp(r); written element-wise so that the compiler vectorises it.
// A NaN stays NaN (the clamps are comparisons, not fmin/fmax, and the build keeps NaN semantics).
inline float exp_clamped(float x) {
  x = x < -87.0f ? -87.0f : x;
  x = x > 88.0f ? 88.0f : x;
  const float k = std::floor(x * 1.44269504088896341f + 0.5f);
  const float r = (x - k * 0.693359375f) + k * 2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  int32_t bits = (static_cast<int32_t>(k) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

inline float sigmoid(float a) { return 1.0f / (1.0f + exp_clamped(-a)); }
inline float tanh_(float a) { return 2.0f / (1.0f + exp_clamped(-2.0f * a)) - 1.0f; }

// acc[b][v] += sum_k xs[b][k * xstride] * w[k * ws + kLanes v .. + kLanes - 1] for b < kBlock, v < CV:
// a register-blocked product of kBlock rows (or, with xstride, columns) of x with K rows of w.
template <int CV>
inline void accumulate(vec (&acc)[kBlock][CV], const float* const (&xs)[kBlock], int64_t K, const float* w,
                       int64_t ws, int64_t xstride = 1) {
  for (int64_t k = 0; k < K; ++k) {
    vec wk[CV];
    for (int v = 0; v < CV; ++v) {
      wk[v] = load(w + k * ws + kLanes * v);
      keep_in_register(wk[v]);
    }
    for (int64_t b = 0; b < kBlock; ++b) {
      const float xb = xs[b][k * xstride];
      for (int v = 0; v < CV; ++v) acc[b][v] += wk[v] * xb;
    }
  }
}

// Packed weights of one direction: px (F1, 3H) and ph (H, 3H), gate columns (r, z, n); bias (3H).
struct Packed {
  std::vector<float> px, ph, bias;
};

Packed pack(const at::Tensor& w_ia, const at::Tensor& w_hh, const at::Tensor& b_hh, int64_t d) {
  const int64_t F1 = w_ia.size(1), H = w_hh.size(2);
  const at::Tensor wi = w_ia.select(0, d).contiguous(), wh = w_hh.select(0, d).contiguous();
  const float* pi = wi.data_ptr<float>();
  const float* ph = wh.data_ptr<float>();
  Packed p;
  p.px.resize(F1 * 3 * H);
  p.ph.resize(H * 3 * H);
  p.bias.assign(b_hh.data_ptr<float>() + d * 3 * H, b_hh.data_ptr<float>() + (d + 1) * 3 * H);
  for (int64_t k = 0; k < F1; ++k) {  // w_ia columns (n, r, z) -> (r, z, n)
    std::memcpy(&p.px[k * 3 * H], pi + k * 3 * H + H, 2 * H * sizeof(float));
    std::memcpy(&p.px[k * 3 * H + 2 * H], pi + k * 3 * H, H * sizeof(float));
  }
  for (int64_t j = 0; j < 3 * H; ++j)
    for (int64_t k = 0; k < H; ++k) p.ph[k * 3 * H + j] = ph[j * H + k];
  return p;
}

// Forward of rows b0 .. b1 of direction d through all S steps.
template <int NV>
void forward_tile(const Packed& w, const float* xa, float* hs, float* sv, int64_t d, int64_t b0, int64_t b1,
                  int64_t S, int64_t B, int64_t F1) {
  constexpr int64_t H = kLanes * NV;
  constexpr int CV = kChunk<NV>;
  constexpr int64_t CW = CV * kLanes;  // columns per chunk
  float gates[kTile * 4 * H];  // per row [r | z | in_n | hn] pre-activations
  const float zeros[H] = {};
  for (int64_t t = 0; t < S; ++t) {
    const float* x_t = xa + ((d * S + t) * B) * F1;
    const float* h_t = hs + ((d * (S + 1) + t) * B) * H;
    float* h_n = hs + ((d * (S + 1) + t + 1) * B) * H;
    float* s_t = sv + ((d * S + t) * B) * 4 * H;
    for (int64_t bb = b0; bb < b1; bb += kBlock) {
      const float* xs[kBlock];
      const float* hr[kBlock];
      for (int64_t b = 0; b < kBlock; ++b) {  // rows past b1 repeat row bb; their results are not kept
        const int64_t row = bb + b < b1 ? bb + b : bb;
        xs[b] = x_t + row * F1;
        hr[b] = t > 0 ? h_t + row * H : zeros;
      }
      float* out = gates + (bb - b0) * 4 * H;
      for (int c = 0; c < 4; ++c) {  // gates r, z, in_n, hn
        const int64_t wc = (c == 3 ? 2 : c) * H;  // the gate's columns in the packed weights
        for (int64_t col = 0; col < H; col += CW) {
          vec acc[kBlock][CV];
          for (int64_t b = 0; b < kBlock; ++b)
            for (int v = 0; v < CV; ++v) acc[b][v] = c == 2 ? vec{} : load(&w.bias[wc + col + kLanes * v]);
          if (c != 3) accumulate<CV>(acc, xs, F1, &w.px[wc + col], 3 * H);
          if (c != 2 && t > 0) accumulate<CV>(acc, hr, H, &w.ph[wc + col], 3 * H);
          for (int64_t b = 0; b < kBlock; ++b)
            for (int v = 0; v < CV; ++v) store(out + b * 4 * H + c * H + col + kLanes * v, acc[b][v]);
        }
      }
    }
    for (int64_t b = b0; b < b1; ++b) {
      const float* gt = gates + (b - b0) * 4 * H;
      const float* h = t > 0 ? h_t + b * H : zeros;
      float* hn = h_n + b * H;
      float* s = s_t + b * 4 * H;
#pragma omp simd
      for (int64_t j = 0; j < H; ++j) {
        const float r = sigmoid(gt[j]);
        const float z = sigmoid(gt[H + j]);
        const float n = tanh_(gt[2 * H + j] + r * gt[3 * H + j]);
        hn[j] = n + z * (h[j] - n);
        s[j] = r;
        s[H + j] = z;
        s[2 * H + j] = n;
        s[3 * H + j] = gt[3 * H + j];
      }
    }
  }
}

// out[r] = init[r] + sum_k x_row(r)[k * xstride] * w[k * ws ..] for rows r < rows, where out and init
// are rows of H floats (init may be out): register blocks of kBlock rows x one column chunk; rows
// past the last are recomputed from the block's first row and not kept.
template <int NV, typename XRow>
inline void add_row_products(const float* init, float* out, int64_t rows, XRow x_row, int64_t xstride,
                             const float* w, int64_t ws, int64_t K) {
  constexpr int64_t H = kLanes * NV;
  constexpr int CV = kChunk<NV>;
  constexpr int64_t CW = CV * kLanes;
  for (int64_t r0 = 0; r0 < rows; r0 += kBlock) {
    int64_t r[kBlock];
    const float* xs[kBlock];
    for (int64_t b = 0; b < kBlock; ++b) {
      r[b] = r0 + b < rows ? r0 + b : r0;
      xs[b] = x_row(r[b]);
    }
    for (int64_t col = 0; col < H; col += CW) {
      vec acc[kBlock][CV];
      for (int64_t b = 0; b < kBlock; ++b)
        for (int v = 0; v < CV; ++v) acc[b][v] = load(init + r[b] * H + col + kLanes * v);
      accumulate<CV>(acc, xs, K, w + col, ws, xstride);
      for (int64_t b = 0; b < kBlock && r0 + b < rows; ++b)
        for (int v = 0; v < CV; ++v) store(out + (r0 + b) * H + col + kLanes * v, acc[b][v]);
    }
  }
}

// out (rows, H) += x^T w over k < K, where x[k][r] = xs0[k * xstride + r] and w[k] = w0 + k * ws.
template <int NV>
inline void accumulate_transposed(float* out, int64_t rows, const float* xs0, int64_t xstride, const float* w0,
                                  int64_t ws, int64_t K) {
  add_row_products<NV>(out, out, rows, [xs0](int64_t r) { return xs0 + r; }, xstride, w0, ws, K);
}

// Per-thread weight-gradient sums of one direction: dw_ia (F1, 3H) columns (n, r, z) stored as three
// (F1, H) blocks, dw_hh (3H, H), the n part of db_hh (H).
struct GradSums {
  float* ia;  // 3 blocks (n, r, z) of (F1, H)
  float* hh;  // (3H, H)
  float* bn;  // (H)
};

// Backward of rows b0 .. b1 of direction d through all steps, adding the weight gradients to sums.
template <int NV>
void backward_tile(const float* whh, const float* dh_last, const float* xa, const float* hs, const float* sv,
                   GradSums sums, int64_t d, int64_t b0, int64_t b1, int64_t S, int64_t B, int64_t F1) {
  constexpr int64_t H = kLanes * NV;
  const int64_t rows = b1 - b0;
  float g[kTile * 4 * H], dh[kTile * H], dz[kTile * H];
  std::memcpy(dh, dh_last + (d * B + b0) * H, rows * H * sizeof(float));
  const float zeros[H] = {};
  for (int64_t t = S - 1; t >= 0; --t) {
    const float* s_t = sv + ((d * S + t) * B) * 4 * H;
    const float* h_t = hs + ((d * (S + 1) + t) * B + b0) * H;
    const float* x_t = xa + ((d * S + t) * B + b0) * F1;
    for (int64_t b = 0; b < rows; ++b) {
      const float* s = s_t + (b0 + b) * 4 * H;
      const float* h = t > 0 ? h_t + b * H : zeros;
      const float* e = dh + b * H;
      float* gr = g + b * 4 * H;
      float* dzr = dz + b * H;
#pragma omp simd
      for (int64_t j = 0; j < H; ++j) {
        const float r = s[j], z = s[H + j], n = s[2 * H + j], de = e[j];
        const float an = de * (1.0f - z) * (1.0f - n * n);  // dL/da_n, a_n = in_n + r gh_n
        gr[j] = an;
        gr[H + j] = an * s[3 * H + j] * r * (1.0f - r);
        gr[2 * H + j] = de * (h[j] - n) * z * (1.0f - z);
        gr[3 * H + j] = an * r;
        dzr[j] = de * z;
      }
    }
    // dw_ia += x_t^T [da_n | da_r | da_z] (the ones column gives the input bias row)
    for (int c = 0; c < 3; ++c)
      accumulate_transposed<NV>(sums.ia + c * F1 * H, F1, x_t, F1, g + c * H, 4 * H, rows);
    for (int64_t b = 0; b < rows; ++b) {
#pragma omp simd
      for (int64_t j = 0; j < H; ++j) sums.bn[j] += g[b * 4 * H + 3 * H + j];
    }
    if (t == 0) break;  // h_0 = 0: no gradient of W_hh, none needed for h_0
    // dw_hh += [da_r | da_z | d gh_n]^T h_t
    accumulate_transposed<NV>(sums.hh, 3 * H, g + H, 4 * H, h_t, H, rows);
    // dh = dz + [da_r | da_z | d gh_n] W_hh
    add_row_products<NV>(dz, dh, rows, [g](int64_t r) { return g + r * 4 * H + H; }, 1, whh, H, 3 * H);
  }
}

void check(bool ok, const char* what) { TORCH_CHECK(ok, "ifl_hybrid_native.bigru: ", what); }

void check_cpu_float(std::initializer_list<const at::Tensor*> ts) {
  for (const at::Tensor* t : ts)
    check(t->device().is_cpu() && t->scalar_type() == at::kFloat && t->is_contiguous(),
          "contiguous CPU float32 tensors only");
}

// f(std::integral_constant<int, H / kLanes>) for the supported hidden sizes.
template <typename F>
void dispatch_hidden(int64_t H, F&& f) {
  switch (H) {
    case 16: f(std::integral_constant<int, 16 / kLanes>{}); break;
    case 32: f(std::integral_constant<int, 32 / kLanes>{}); break;
    case 64: f(std::integral_constant<int, 64 / kLanes>{}); break;
    case 128: f(std::integral_constant<int, 128 / kLanes>{}); break;
    default: TORCH_CHECK(false, "ifl_hybrid_native.bigru: hidden size must be 16, 32, 64 or 128, got ", H);
  }
}

void bigru_forward(const at::Tensor& xa, const at::Tensor& w_ia, const at::Tensor& w_hh, const at::Tensor& b_hh,
                   at::Tensor hs, at::Tensor sv) {
  check_cpu_float({&xa, &w_ia, &w_hh, &b_hh, &hs, &sv});
  check(xa.dim() == 4, "xa must be (D, S, B, F1)");
  const int64_t D = xa.size(0), S = xa.size(1), B = xa.size(2), F1 = xa.size(3), H = w_hh.size(2);
  check(w_ia.sizes() == at::IntArrayRef({D, F1, 3 * H}), "w_ia must be (D, F1, 3H)");
  check(w_hh.sizes() == at::IntArrayRef({D, 3 * H, H}), "w_hh must be (D, 3H, H)");
  check(b_hh.sizes() == at::IntArrayRef({D, 3 * H}), "b_hh must be (D, 3H)");
  check(hs.sizes() == at::IntArrayRef({D, S + 1, B, H}), "hs must be (D, S + 1, B, H)");
  check(sv.sizes() == at::IntArrayRef({D, S, B, 4 * H}), "sv must be (D, S, B, 4H)");
  std::vector<Packed> packed;
  for (int64_t d = 0; d < D; ++d) packed.push_back(pack(w_ia, w_hh, b_hh, d));
  hs.select(1, 0).zero_();
  const float* px = xa.data_ptr<float>();
  float* phs = hs.data_ptr<float>();
  float* psv = sv.data_ptr<float>();
  const int64_t tiles = (B + kTile - 1) / kTile;
  dispatch_hidden(H, [&](auto nv) {
    at::parallel_for(0, D * tiles, 1, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        const int64_t d = i / tiles, b0 = (i % tiles) * kTile;
        forward_tile<decltype(nv)::value>(packed[d], px, phs, psv, d, b0, std::min(b0 + kTile, B), S, B, F1);
      }
    });
  });
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> bigru_backward(const at::Tensor& dh_last, const at::Tensor& xa,
                                                              const at::Tensor& w_hh, const at::Tensor& hs,
                                                              const at::Tensor& sv) {
  check_cpu_float({&dh_last, &xa, &w_hh, &hs, &sv});
  const int64_t D = xa.size(0), S = xa.size(1), B = xa.size(2), F1 = xa.size(3), H = w_hh.size(2);
  check(dh_last.sizes() == at::IntArrayRef({D, B, H}), "dh must be (D, B, H)");
  check(w_hh.sizes() == at::IntArrayRef({D, 3 * H, H}), "w_hh must be (D, 3H, H)");
  check(hs.sizes() == at::IntArrayRef({D, S + 1, B, H}), "hs must be (D, S + 1, B, H)");
  check(sv.sizes() == at::IntArrayRef({D, S, B, 4 * H}), "sv must be (D, S, B, 4H)");
  const float* pwh = w_hh.data_ptr<float>();
  const float* pdh = dh_last.data_ptr<float>();
  const float* pxa = xa.data_ptr<float>();
  const float* phs = hs.data_ptr<float>();
  const float* psv = sv.data_ptr<float>();
  const int64_t tiles = (B + kTile - 1) / kTile;
  const int64_t per_dir = 3 * F1 * H + 3 * H * H + H;
  // one set of sums per thread and direction, added up in a fixed order afterwards (deterministic)
  at::Tensor sums = at::zeros({at::get_num_threads(), D, per_dir}, xa.options());
  float* psum = sums.data_ptr<float>();
  dispatch_hidden(H, [&](auto nv) {
    constexpr int NV = decltype(nv)::value;
    at::parallel_for(0, D * tiles, 1, [&](int64_t begin, int64_t end) {
      const int64_t tid = at::get_thread_num();
      for (int64_t i = begin; i < end; ++i) {
        const int64_t d = i / tiles, b0 = (i % tiles) * kTile;
        float* base = psum + (tid * D + d) * per_dir;
        GradSums gs{base, base + 3 * F1 * H, base + 3 * F1 * H + 3 * H * H};
        backward_tile<NV>(pwh + d * 3 * H * H, pdh, pxa, phs, psv, gs, d, b0, std::min(b0 + kTile, B), S, B, F1);
      }
    });
  });
  const at::Tensor total = sums.sum(0);  // (D, per_dir)
  // (D, 3, F1, H) blocks (n, r, z) -> (D, F1, 3H) with columns (n, r, z)
  at::Tensor dw_ia = total.narrow(1, 0, 3 * F1 * H).view({D, 3, F1, H}).permute({0, 2, 1, 3}).reshape({D, F1, 3 * H});
  at::Tensor dw_hh = total.narrow(1, 3 * F1 * H, 3 * H * H).reshape({D, 3 * H, H});
  at::Tensor db_hh = at::cat({dw_ia.select(1, F1 - 1).narrow(1, H, 2 * H), total.narrow(1, per_dir - H, H)}, 1);
  return {dw_ia, dw_hh, db_hh};
}

}  // namespace

TORCH_LIBRARY(ifl_hybrid_native, m) {
  m.def("bigru_forward(Tensor xa, Tensor w_ia, Tensor w_hh, Tensor b_hh, Tensor(a!) hs, Tensor(b!) sv) -> ()",
        &bigru_forward);
  m.def("bigru_backward(Tensor dh, Tensor xa, Tensor w_hh, Tensor hs, Tensor sv) -> (Tensor, Tensor, Tensor)",
        &bigru_backward);
}
