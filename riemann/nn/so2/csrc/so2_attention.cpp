// Fused kernel of one SO(2) attention layer (riemann/nn/so2/layer.py, edge_attention):
// the forward pass and its gradients.
//
// Each destination node's incoming edges are processed in blocks of 16 whose buffers (about
// 50 kB at degree 4, 8 channels) stay in the core's cache: gather of the source features,
// each edge's frame tables from its vector, the radial MLP, rotation into the edge's
// frame (two rotations about y and two sparse products with the constant J),
// radial scaling, the SO(2) maps, rotation back, attention logits and the weighted sums,
// with an online softmax across blocks. The PyTorch path streams every one of these steps
// through memory. Nodes are split between threads with at::parallel_for.
//
// The backward pass keeps nothing per edge: the forward pass leaves, per node and head, the
// softmax's peak logit and normaliser and the attention-weighted order-0 inputs (what the
// gates are made of), and the backward pass recomputes each block's messages from the inputs,
// then runs the same steps in reverse order in the same blocks. Gradients of the weights
// and of the source features (a source feeds many nodes) are summed in one buffer per
// thread, in double whatever T (sums over every edge: float32 would lose digits that
// the PyTorch path's blocked products keep), then across threads.
//
// Layouts: a "row" is one order-major coefficient r (riemann.nn.wigner.order_major_layout)
// and holds C channels; a buffer holds row r, channel c, edge e of the block at
// (r * C + c) * 16 + e. The per-edge inputs come in the same blocks (block, row, edge), each
// node's edges padded to whole blocks with empty slots of envelope 0, so that a block's
// inputs are one contiguous read.

#include <torch/extension.h>

#include <ATen/Parallel.h>
#ifdef __AVX2__
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

namespace {

constexpr int64_t W = 16;  // edges per block (lanes)

// Rows of a product that accumulate in registers at once: half the vector registers
// (32 with AVX-512, 16 otherwise) hold them, each row W lanes of T.
template <typename T>
constexpr int64_t register_rows() {
#ifdef __AVX512F__
  constexpr int64_t registers = 32, vector_bytes = 64;
#else
  constexpr int64_t registers = 16, vector_bytes = 32;
#endif
  constexpr int64_t per_row = std::max<int64_t>(1, W * sizeof(T) / vector_bytes);
  return std::max<int64_t>(1, std::min<int64_t>(8, registers / 2 / per_row));
}

template <typename T>
struct Sparse {  // CSR rows of a (K, K) matrix
  const int64_t* ptr;
  const int64_t* col;
  const T* val;
};

template <typename T>
struct Layer {
  const T* x;          // (N_src, K_in * C) source features
  const T* q;          // (N, K * C) queries
  const int64_t* ptr;  // (N + 1,) first block of each node
  const int64_t* src;  // (blocks, W) source of each slot
  const T* vec;        // (blocks, 3, W) edge vectors
  const T* emb;        // (blocks, B, W) radial basis
  const T* envelope;   // (blocks, W), 0 in empty slots
  const T *w1, *b1, *w2, *b2, *w3, *b3;  // radial MLP: B -> H1 -> H2 -> R (tied rows)
  const int64_t* radial_row;  // (K_in * C,) row of the radial output of each input entry
  const T* w0;                // (G + (L + 1) C, (l_in + 1) C)
  std::vector<const T*> blocks;  // m = 1..l_in: (2 n_out, 2 n_in)
  const int64_t* partner;        // (K,)
  const int64_t* order;          // (K,) signed order m of each row
  Sparse<T> j, jt;
  int64_t K, K_in, C, H, G, B, H1, H2, R, lmax, l_in;
  T logit_scale;
  T* total;   // (N, K * C)
  T* gates;   // (N, G)
  T* softmax;  // (N, H, 2) each head's peak logit and 1 / normaliser, for the backward
  T* pooled;  // (N, H * (l_in + 1) C) attention-weighted scaled order-0 inputs, likewise
};

// Per-thread buffers of one block, and one node's running sums.
template <typename T>
struct Workspace {
  std::vector<T> a, b, y, tables, pre1, sig1, hidden1, pre2, sig2, hidden2, scale, partial,
      weight, total, pooled, peak, sum;
  explicit Workspace(const Layer<T>& l)
      : a(l.K * l.C * W), b(l.K * l.C * W), y(l.K * l.C * W), tables(4 * l.K * W),
        pre1(l.H1 * W), sig1(l.H1 * W), hidden1(l.H1 * W), pre2(l.H2 * W), sig2(l.H2 * W),
        hidden2(l.H2 * W), scale(l.R * W),
        partial(l.C * W), weight(l.H * W), total(l.K * l.C * W),
        pooled(l.H * (l.l_in + 1) * l.C * W), peak(l.H), sum(l.H) {}
};

// out[r] = sum_s M[r, s] in[s] over rows of C * W entries; `in` has `rows_in` rows.
template <typename T>
void sparse_rows(const Sparse<T>& m, int64_t rows_out, int64_t rows_in,
                 const T* __restrict__ in, T* __restrict__ out, int64_t width) {
  for (int64_t r = 0; r < rows_out; ++r) {
    T* o = out + r * width;
    std::fill(o, o + width, T(0));
    for (int64_t p = m.ptr[r]; p < m.ptr[r + 1]; ++p) {
      const int64_t s = m.col[p];
      if (s >= rows_in) continue;
      const T w = m.val[p];
      const T* x = in + s * width;
#pragma omp simd
      for (int64_t i = 0; i < width; ++i) o[i] += w * x[i];
    }
  }
}

// out = D_y(sign t) in: cos(m t) in[r] - sign sin(m t) in[partner r], per edge.
template <typename T>
void about_y(const int64_t* partner, int64_t rows, int64_t C, const T* __restrict__ cos,
             const T* __restrict__ sin, T sign, const T* __restrict__ in, T* __restrict__ out) {
  for (int64_t r = 0; r < rows; ++r) {
    const T* c_r = cos + r * W;
    const T* s_r = sin + r * W;
    for (int64_t c = 0; c < C; ++c) {
      const T* x = in + (r * C + c) * W;
      const T* p = in + (partner[r] * C + c) * W;
      T* o = out + (r * C + c) * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) o[e] = c_r[e] * x[e] - sign * s_r[e] * p[e];
    }
  }
}

// out (rows_out, W) = w (rows_out x cols, leading dimension ld) in (cols, W) [+ bias].
// register_rows() output rows accumulate in registers.
template <typename T>
void dense_rows(const T* __restrict__ w, int64_t ld, int64_t rows_out, int64_t cols,
                const T* __restrict__ in, T* __restrict__ out,
                const T* __restrict__ bias = nullptr) {
  constexpr int64_t RB = register_rows<T>();
  int64_t o = 0;
  for (; o + RB <= rows_out; o += RB) {
    T acc[RB][W];
    for (int64_t r = 0; r < RB; ++r)
      for (int64_t e = 0; e < W; ++e) acc[r][e] = bias ? bias[o + r] : T(0);
    const T* wo = w + o * ld;
    for (int64_t i = 0; i < cols; ++i) {
      const T* x = in + i * W;
      for (int64_t r = 0; r < RB; ++r) {
        const T wr = wo[r * ld + i];
#pragma omp simd
        for (int64_t e = 0; e < W; ++e) acc[r][e] += wr * x[e];
      }
    }
    for (int64_t r = 0; r < RB; ++r)
      for (int64_t e = 0; e < W; ++e) out[(o + r) * W + e] = acc[r][e];
  }
  for (; o < rows_out; ++o) {
    T acc[W];
    for (int64_t e = 0; e < W; ++e) acc[e] = bias ? bias[o] : T(0);
    for (int64_t i = 0; i < cols; ++i) {
      const T wi = w[o * ld + i];
      const T* x = in + i * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) acc[e] += wi * x[e];
    }
    for (int64_t e = 0; e < W; ++e) out[o * W + e] = acc[e];
  }
}

// exp(x) = 2^n exp(r), |r| <= ln(2) / 2, by its Taylor polynomial (relative error below
// 1e-8 in float and 1e-16 in double): std::exp does not vectorise, and the radial MLP's
// SiLU needs 64 of them per edge. Inputs are clamped to the finite range of T.
template <typename T>
inline T exp_vectorisable(T x) {
  constexpr bool single = sizeof(T) == 4;
  constexpr T lo = single ? T(-87) : T(-708), hi = single ? T(88) : T(709);
  constexpr int terms = single ? 8 : 14;
  x = std::min(std::max(x, lo), hi);
  const T n = std::nearbyint(x * T(1.4426950408889634));  // x / ln 2
  const T r = x - n * T(0.6931471805599453);
  T p = T(1);  // Horner: 1 + r (1 + r/2 (1 + r/3 (...)))
  for (int k = terms - 1; k >= 1; --k) p = T(1) + p * r * (T(1) / T(k));
  using Bits = std::conditional_t<single, int32_t, int64_t>;
  const Bits exponent = (static_cast<Bits>(n) + (single ? 127 : 1023)) << (single ? 23 : 52);
  T scale;
  std::memcpy(&scale, &exponent, sizeof(T));
  return p * scale;
}

// out = z * sigmoid(z), and sigmoid(z) into `sig` (for the backward pass).
template <typename T>
void silu(const T* __restrict__ z, T* __restrict__ out, T* __restrict__ sig, int64_t n) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) {
    sig[i] = T(1) / (T(1) + exp_vectorisable(-z[i]));
    out[i] = z[i] * sig[i];
  }
}

// d <- d * silu'(z), silu'(z) = s (1 + z (1 - s)) with s = sigmoid(z).
template <typename T>
void silu_backward(const T* __restrict__ z, const T* __restrict__ sig, T* __restrict__ d,
                   int64_t n) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) d[i] *= sig[i] * (T(1) + z[i] * (T(1) - sig[i]));
}

// The rotation tables of block `blk`, (4K, W): cos(m_r a), sin(m_r a), cos(m_r b),
// sin(m_r b) with the edge direction u = (sin b sin a, cos b, sin b cos a), as
// riemann.nn.wigner.edge_angles and multiple_angles compute them.
template <typename T>
void frame_tables(const Layer<T>& l, int64_t blk, T* __restrict__ out) {
  const int64_t K = l.K, L = l.lmax;
  const T* v = l.vec + blk * 3 * W;
  constexpr T eps = T(1e-12);
  for (int64_t e = 0; e < W; ++e) {
    const T norm = std::max(std::sqrt(v[e] * v[e] + v[W + e] * v[W + e] +
                                      v[2 * W + e] * v[2 * W + e]), eps);
    const T x = v[e] / norm, y = v[W + e] / norm, z = v[2 * W + e] / norm;
    const T rho2 = x * x + z * z;
    const bool polar = rho2 <= eps * eps;
    const T rho = std::sqrt(polar ? T(1) : rho2);
    const T angles[2][2] = {{polar ? T(1) : z / rho, polar ? T(0) : x / rho},
                            {std::min(std::max(y, T(-1)), T(1)), polar ? T(0) : rho}};
    for (int t = 0; t < 2; ++t) {  // multiple angles by the angle-addition recursion
      T c[16] = {T(1)}, s[16] = {T(0)};
      for (int64_t m = 1; m <= L; ++m) {
        c[m] = c[m - 1] * angles[t][0] - s[m - 1] * angles[t][1];
        s[m] = s[m - 1] * angles[t][0] + c[m - 1] * angles[t][1];
      }
      T* cos = out + 2 * t * K * W;
      T* sin = cos + K * W;
      for (int64_t r = 0; r < K; ++r) {
        const int64_t m = l.order[r];
        cos[r * W + e] = c[m < 0 ? -m : m];
        sin[r * W + e] = m < 0 ? -s[-m] : s[m];
      }
    }
  }
}

// The message of each slot of block `blk` (into ws.y, global frame) and the scaled
// inputs in the edge frame (left in ws.a); with `rotated`, the inputs before the radial
// scaling too (the backward pass needs them).
template <typename T>
void block_messages(const Layer<T>& l, int64_t blk, Workspace<T>& ws, T* rotated = nullptr) {
  const int64_t K = l.K, C = l.C, in_entries = l.K_in * C, width = C * W;
  T* a = ws.a.data();
  T* b = ws.b.data();
  T* y = ws.y.data();
  for (int64_t e = 0; e < W; ++e) {  // gather, slots into the last axis
    const T* x = l.x + l.src[blk * W + e] * in_entries;
    for (int64_t i = 0; i < in_entries; ++i) a[i * W + e] = x[i];
  }
  // Radial MLP of the edge lengths: one weight per (m >= 0, l, channel) input entry.
  dense_rows(l.w1, l.B, l.H1, l.B, l.emb + blk * l.B * W, ws.pre1.data(), l.b1);
  silu(ws.pre1.data(), ws.hidden1.data(), ws.sig1.data(), l.H1 * W);
  dense_rows(l.w2, l.H1, l.H2, l.H1, ws.hidden1.data(), ws.pre2.data(), l.b2);
  silu(ws.pre2.data(), ws.hidden2.data(), ws.sig2.data(), l.H2 * W);
  dense_rows(l.w3, l.H2, l.R, l.H2, ws.hidden2.data(), ws.scale.data(), l.b3);
  frame_tables(l, blk, ws.tables.data());
  const T* cos_a = ws.tables.data();
  const T* sin_a = cos_a + K * W;
  const T* cos_b = sin_a + K * W;
  const T* sin_b = cos_b + K * W;
  if (l.l_in) {  // into the edge frame: J D_y(-b) J^T D_y(-a) x
    about_y(l.partner, K, C, cos_a, sin_a, T(-1), a, b);
    sparse_rows(l.jt, K, K, b, a, width);
    about_y(l.partner, K, C, cos_b, sin_b, T(-1), a, b);
    sparse_rows(l.j, K, K, b, a, width);
  }
  if (rotated) std::copy(a, a + in_entries * W, rotated);
  for (int64_t i = 0; i < in_entries; ++i) {  // radial weights
    T* __restrict__ x = a + i * W;
    const T* __restrict__ s = ws.scale.data() + l.radial_row[i] * W;
#pragma omp simd
    for (int64_t e = 0; e < W; ++e) x[e] *= s[e];
  }
  // SO(2) maps: order 0 (W0's rows after the gates), then each m > 0 block.
  const int64_t in0 = (l.l_in + 1) * C, out0 = (l.lmax + 1) * C;
  dense_rows(l.w0 + l.G * in0, in0, out0, in0, a, y);
  int64_t offset = in0;  // the same in input and output: m > 0 needs l_in = lmax
  for (int64_t m = 1; m <= l.l_in; ++m) {
    const int64_t rows = 2 * (l.lmax - m + 1) * C;
    dense_rows(l.blocks[m - 1], rows, rows, rows, a + offset * W, y + offset * W);
    offset += rows;
  }
  // Back to the global frame: D_y(a) J D_y(b) J^T y.
  sparse_rows(l.jt, K, l.l_in ? K : l.lmax + 1, y, b, width);
  about_y(l.partner, K, C, cos_b, sin_b, T(1), b, y);
  sparse_rows(l.j, K, K, y, b, width);
  about_y(l.partner, K, C, cos_a, sin_a, T(1), b, y);
}

// Online softmax: fold one block's messages into the node's running sums.
template <typename T>
void accumulate_block(const Layer<T>& l, int64_t n, int64_t blk, Workspace<T>& ws) {
  const int64_t K = l.K, C = l.C, per_head = C / l.H;
  const T* q = l.q + n * K * C;
  const T* y = ws.y.data();
  const T* envelope = l.envelope + blk * W;
  std::fill(ws.partial.begin(), ws.partial.end(), T(0));
  for (int64_t r = 0; r < K; ++r)  // per-channel partial logits: C independent chains
    for (int64_t c = 0; c < C; ++c) {
      const T qc = q[r * C + c];
      const T* __restrict__ msg = y + (r * C + c) * W;
      T* __restrict__ part = ws.partial.data() + c * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) part[e] += qc * msg[e];
    }
  for (int64_t h = 0; h < l.H; ++h) {
    T logits[W];
    for (int64_t e = 0; e < W; ++e) logits[e] = T(0);
    for (int64_t c = h * per_head; c < (h + 1) * per_head; ++c)
      for (int64_t e = 0; e < W; ++e) logits[e] += ws.partial[c * W + e];
    T peak = ws.peak[h];
    for (int64_t e = 0; e < W; ++e)
      if (envelope[e] > 0) peak = std::max(peak, logits[e] * l.logit_scale);
    const T rescale = std::exp(ws.peak[h] - peak);  // 0 before the first live edge
    T* weight = ws.weight.data() + h * W;
    T sum = 0;
    for (int64_t e = 0; e < W; ++e) {
      weight[e] = envelope[e] > 0 ? std::exp(logits[e] * l.logit_scale - peak) * envelope[e]
                                  : T(0);
      sum += weight[e];
    }
    ws.sum[h] = ws.sum[h] * rescale + sum;
    ws.peak[h] = peak;
    for (int64_t r = 0; r < K; ++r)
      for (int64_t c = h * per_head; c < (h + 1) * per_head; ++c) {
        T* __restrict__ acc = ws.total.data() + (r * C + c) * W;
        const T* __restrict__ msg = y + (r * C + c) * W;
#pragma omp simd
        for (int64_t e = 0; e < W; ++e) acc[e] = acc[e] * rescale + weight[e] * msg[e];
      }
    // Gates are linear in the scaled order-0 inputs: pool those, apply W0's gate rows last.
    const int64_t in0 = (l.l_in + 1) * C;
    for (int64_t i = 0; l.G && i < in0; ++i) {
      T* __restrict__ acc = ws.pooled.data() + (h * in0 + i) * W;
      const T* __restrict__ x = ws.a.data() + i * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) acc[e] = acc[e] * rescale + weight[e] * x[e];
    }
  }
}

template <typename T>
inline __attribute__((always_inline)) T lane_sum(const T* __restrict__ x) {
  T s = 0;
#pragma omp simd reduction(+ : s)
  for (int64_t e = 0; e < W; ++e) s += x[e];
  return s;
}

template <typename T>
void node_attention(const Layer<T>& l, int64_t n, Workspace<T>& ws) {
  const int64_t C = l.C, KC = l.K * C;
  const int64_t in0 = (l.l_in + 1) * C, per_head = C / l.H, gates_per_head = l.G / l.H;
  std::fill(ws.total.begin(), ws.total.end(), T(0));
  std::fill(ws.pooled.begin(), ws.pooled.end(), T(0));
  std::fill(ws.peak.begin(), ws.peak.end(), -std::numeric_limits<T>::infinity());
  std::fill(ws.sum.begin(), ws.sum.end(), T(0));
  for (int64_t blk = l.ptr[n]; blk < l.ptr[n + 1]; ++blk) {
    bool live = false;
    for (int64_t e = 0; e < W; ++e) live |= l.envelope[blk * W + e] > 0;
    if (!live) continue;  // weighs nothing
    block_messages(l, blk, ws);
    accumulate_block(l, n, blk, ws);
  }
  T* total = l.total + n * KC;
  for (int64_t h = 0; h < l.H; ++h) ws.sum[h] = T(1) / std::max(ws.sum[h], T(1e-12));
  for (int64_t r = 0; r < l.K; ++r)
    for (int64_t c = 0; c < C; ++c)
      total[r * C + c] = lane_sum(ws.total.data() + (r * C + c) * W) * ws.sum[c / per_head];
  for (int64_t i = 0; l.G && i < l.H * in0; ++i) ws.pooled[i] = lane_sum(ws.pooled.data() + i * W);
  for (int64_t h = 0; h < l.H; ++h) {
    l.softmax[2 * (n * l.H + h)] = ws.peak[h];
    l.softmax[2 * (n * l.H + h) + 1] = ws.sum[h];  // now 1 / sum
    for (int64_t i = 0; i < in0; ++i)
      l.pooled[(n * l.H + h) * in0 + i] = l.G ? ws.pooled[h * in0 + i] * ws.sum[h] : T(0);
  }
  for (int64_t g = 0; g < l.G; ++g) {
    const int64_t h = g / gates_per_head;
    const T* w = l.w0 + g * in0;
    const T* pooled = ws.pooled.data() + h * in0;  // the sums, now in the first H * in0
    T s = 0;
    for (int64_t i = 0; i < in0; ++i) s += w[i] * pooled[i];
    l.gates[n * l.G + g] = s * ws.sum[h];  // now 1 / sum
  }
}

// ---------------------------------------------------------------------------------------
// Backward pass.

constexpr int64_t padded(int64_t cols) { return (cols + W - 1) / W * W; }

#ifdef __AVX2__
// dst rows 0..7 (leading dimension ld_dst) = the 8 x 8 tile at src (ld_src) transposed.
inline void transpose8(const float* src, int64_t ld_src, float* dst, int64_t ld_dst) {
  __m256 r[8], t[8];
  for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_ps(src + k * ld_src);
  for (int k = 0; k < 8; k += 2) {
    t[k] = _mm256_unpacklo_ps(r[k], r[k + 1]);
    t[k + 1] = _mm256_unpackhi_ps(r[k], r[k + 1]);
  }
  for (int k = 0; k < 8; k += 4) {
    r[k] = _mm256_shuffle_ps(t[k], t[k + 2], _MM_SHUFFLE(1, 0, 1, 0));
    r[k + 1] = _mm256_shuffle_ps(t[k], t[k + 2], _MM_SHUFFLE(3, 2, 3, 2));
    r[k + 2] = _mm256_shuffle_ps(t[k + 1], t[k + 3], _MM_SHUFFLE(1, 0, 1, 0));
    r[k + 3] = _mm256_shuffle_ps(t[k + 1], t[k + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int k = 0; k < 4; ++k) {
    _mm256_storeu_ps(dst + k * ld_dst, _mm256_permute2f128_ps(r[k], r[k + 4], 0x20));
    _mm256_storeu_ps(dst + (k + 4) * ld_dst, _mm256_permute2f128_ps(r[k], r[k + 4], 0x31));
  }
}
#endif

// scratch (W, stride) = in (cols, W) transposed, the columns from cols to stride zero: in
// 8 x 8 tiles of vector registers where the CPU has them (float), element by element
// otherwise.
template <typename T>
void transpose_lanes(const T* __restrict__ in, int64_t cols, T* __restrict__ scratch,
                     int64_t stride) {
  int64_t done = 0;
#ifdef __AVX2__
  if constexpr (std::is_same_v<T, float>) {
    for (; done + 8 <= cols; done += 8)
      for (int64_t e = 0; e < W; e += 8)
        transpose8(in + done * W + e, W, scratch + e * stride + done, stride);
  }
#endif
  for (int64_t e = 0; e < W; ++e) {
    for (int64_t i = done; i < cols; ++i) scratch[e * stride + i] = in[i * W + e];
    for (int64_t i = cols; i < stride; ++i) scratch[e * stride + i] = T(0);
  }
}

// acc (rows_out x cols, leading dimension ld) += dout (rows_out, W) in^T, in (cols, W):
// the weight gradient of dense_rows over one block. `scratch` (W, padded(cols)) takes `in`
// transposed, so that register_rows() output rows accumulate W columns at a time in
// registers.
template <typename T>
void outer_accumulate(const T* __restrict__ dout, int64_t rows_out, const T* __restrict__ in,
                      int64_t cols, double* __restrict__ acc, int64_t ld, T* __restrict__ scratch) {
  const int64_t stride = padded(cols);
  transpose_lanes(in, cols, scratch, stride);
  constexpr int64_t RB = register_rows<T>();
  int64_t o = 0;
  for (; o < rows_out; o += RB) {
    const int64_t rows = std::min(RB, rows_out - o);
    for (int64_t i0 = 0; i0 < stride; i0 += W) {
      T sums[RB][W] = {};
      for (int64_t e = 0; e < W; ++e) {
        const T* __restrict__ x = scratch + e * stride + i0;
        for (int64_t r = 0; r < RB; ++r) {
          const T d = r < rows ? dout[(o + r) * W + e] : T(0);
#pragma omp simd
          for (int64_t i = 0; i < W; ++i) sums[r][i] += d * x[i];
        }
      }
      const int64_t n = std::min(W, cols - i0);
      for (int64_t r = 0; r < rows; ++r)
        for (int64_t i = 0; i < n; ++i) acc[(o + r) * ld + i0 + i] += sums[r][i];
    }
  }
}

// What the backward pass reads besides the forward's inputs, and where it writes.
template <typename T>
struct Backward {
  const T* d_total;  // (N, K * C)
  const T* d_gates;  // (N, G)
  const T* total;    // (N, K * C) forward outputs
  const T* softmax;  // (N, H, 2)
  const T* pooled;   // (N, H * in0)
  const T* w0t;      // (in0, out0): W0's message rows, transposed
  std::vector<const T*> blocks_t;  // each block, transposed
  const T *w1t, *w2t, *w3t;        // (B, H1), (H1, H2), (H2, R)
  T* d_q;                          // (N, K * C)
  T* d_emb;                        // (blocks, B, W), or null
  // Offsets into each thread's gradient buffer: source features, then the weights.
  int64_t x, w1, b1, w2, b2, w3, b3, w0, size;
  std::vector<int64_t> blocks;
};

// Per-thread buffers of the backward pass over one block, besides the forward's.
template <typename T>
struct BackwardWorkspace {
  Workspace<T> fw;
  std::vector<T> rotated, d_msg, d_in, d_scale, d_hidden2, d_hidden1, scratch, d_q, part_q,
      part_t, alpha, d_logit, d_pooled, dot;
  explicit BackwardWorkspace(const Layer<T>& l)
      : fw(l), rotated(l.K_in * l.C * W), d_msg(l.K * l.C * W), d_in(l.K * l.C * W),
        d_scale(l.R * W), d_hidden2(l.H2 * W), d_hidden1(l.H1 * W),
        scratch(padded(std::max({l.K * l.C, l.H1, l.H2, l.B})) * W), d_q(l.K * l.C * W),
        part_q(l.C * W), part_t(l.C * W), alpha(l.H * W), d_logit(l.H * W),
        d_pooled(l.H * (l.l_in + 1) * l.C), dot(l.H) {}
};

// acc[r] += sum over the block's slots of d[r]: a bias gradient.
template <typename T>
void bias_accumulate(const T* __restrict__ d, int64_t rows, double* __restrict__ acc) {
  for (int64_t r = 0; r < rows; ++r) acc[r] += lane_sum(d + r * W);
}

// The attention weights of block `blk` (ws.alpha) from its recomputed messages, and the
// gradients of their logits (ws.d_logit): d logit = scale alpha (d alpha - <d alpha>_alpha).
template <typename T>
void attention_backward(const Layer<T>& l, const Backward<T>& g, int64_t n, int64_t blk,
                        BackwardWorkspace<T>& ws) {
  const int64_t K = l.K, C = l.C, per_head = C / l.H, in0 = (l.l_in + 1) * C;
  const T* q = l.q + n * K * C;
  const T* d_total = g.d_total + n * K * C;
  const T* msg = ws.fw.y.data();
  const T* inputs = ws.fw.a.data();
  const T* envelope = l.envelope + blk * W;
  std::fill(ws.part_q.begin(), ws.part_q.end(), T(0));
  std::fill(ws.part_t.begin(), ws.part_t.end(), T(0));
  for (int64_t r = 0; r < K; ++r)
    for (int64_t c = 0; c < C; ++c) {
      const T qc = q[r * C + c], tc = d_total[r * C + c];
      const T* __restrict__ m = msg + (r * C + c) * W;
      T* __restrict__ pq = ws.part_q.data() + c * W;
      T* __restrict__ pt = ws.part_t.data() + c * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) {
        pq[e] += qc * m[e];
        pt[e] += tc * m[e];
      }
    }
  for (int64_t h = 0; h < l.H; ++h) {
    T logits[W] = {}, d_alpha[W] = {};
    for (int64_t c = h * per_head; c < (h + 1) * per_head; ++c)
      for (int64_t e = 0; e < W; ++e) {
        logits[e] += ws.part_q[c * W + e];
        d_alpha[e] += ws.part_t[c * W + e];
      }
    for (int64_t i = 0; l.G && i < in0; ++i) {  // the gates pool the scaled order-0 inputs
      const T p = ws.d_pooled[h * in0 + i];
      const T* __restrict__ x = inputs + i * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) d_alpha[e] += p * x[e];
    }
    const T peak = g.softmax[2 * (n * l.H + h)], inverse = g.softmax[2 * (n * l.H + h) + 1];
    T* alpha = ws.alpha.data() + h * W;
    T* d_logit = ws.d_logit.data() + h * W;
    for (int64_t e = 0; e < W; ++e) {
      alpha[e] = envelope[e] > 0
                     ? std::exp(logits[e] * l.logit_scale - peak) * envelope[e] * inverse
                     : T(0);
      d_logit[e] = l.logit_scale * alpha[e] * (d_alpha[e] - ws.dot[h]);
    }
  }
}

// The gradients of one block's scaled inputs (into ws.d_in, edge frame) from those of its
// messages, and of the SO(2) maps (into acc).
template <typename T>
void maps_backward(const Layer<T>& l, const Backward<T>& g, BackwardWorkspace<T>& ws, double* acc) {
  const int64_t C = l.C, in0 = (l.l_in + 1) * C, out0 = (l.lmax + 1) * C;
  const T* d_y = ws.d_msg.data();
  const T* inputs = ws.fw.a.data();
  T* d_in = ws.d_in.data();
  dense_rows(g.w0t, out0, in0, out0, d_y, d_in);
  outer_accumulate(d_y, out0, inputs, in0, acc + g.w0 + l.G * in0, in0, ws.scratch.data());
  for (int64_t h = 0; l.G && h < l.H; ++h)  // through the gates' pooling
    for (int64_t i = 0; i < in0; ++i) {
      const T p = ws.d_pooled[h * in0 + i];
      const T* __restrict__ alpha = ws.alpha.data() + h * W;
      T* __restrict__ d = d_in + i * W;
#pragma omp simd
      for (int64_t e = 0; e < W; ++e) d[e] += alpha[e] * p;
    }
  int64_t offset = in0;
  for (int64_t m = 1; m <= l.l_in; ++m) {
    const int64_t rows = 2 * (l.lmax - m + 1) * C;
    dense_rows(g.blocks_t[m - 1], rows, rows, rows, d_y + offset * W, d_in + offset * W);
    outer_accumulate(d_y + offset * W, rows, inputs + offset * W, rows, acc + g.blocks[m - 1],
                     rows, ws.scratch.data());
    offset += rows;
  }
}

// The radial scaling and MLP in reverse: ws.d_in becomes the gradient of the unscaled
// inputs, the MLP's weights (and the radial basis, where asked) get theirs.
template <typename T>
void radial_backward(const Layer<T>& l, const Backward<T>& g, int64_t blk,
                     BackwardWorkspace<T>& ws, double* acc) {
  const int64_t in_entries = l.K_in * l.C;
  T* d_scale = ws.d_scale.data();
  std::fill(ws.d_scale.begin(), ws.d_scale.end(), T(0));
  for (int64_t i = 0; i < in_entries; ++i) {
    T* __restrict__ d = ws.d_in.data() + i * W;
    const T* __restrict__ x = ws.rotated.data() + i * W;
    const T* __restrict__ s = ws.fw.scale.data() + l.radial_row[i] * W;
    T* __restrict__ ds = d_scale + l.radial_row[i] * W;
#pragma omp simd
    for (int64_t e = 0; e < W; ++e) {
      ds[e] += d[e] * x[e];
      d[e] *= s[e];
    }
  }
  T* scratch = ws.scratch.data();
  outer_accumulate(d_scale, l.R, ws.fw.hidden2.data(), l.H2, acc + g.w3, l.H2, scratch);
  bias_accumulate(d_scale, l.R, acc + g.b3);
  dense_rows(g.w3t, l.R, l.H2, l.R, d_scale, ws.d_hidden2.data());
  silu_backward(ws.fw.pre2.data(), ws.fw.sig2.data(), ws.d_hidden2.data(), l.H2 * W);
  outer_accumulate(ws.d_hidden2.data(), l.H2, ws.fw.hidden1.data(), l.H1, acc + g.w2, l.H1,
                   scratch);
  bias_accumulate(ws.d_hidden2.data(), l.H2, acc + g.b2);
  dense_rows(g.w2t, l.H2, l.H1, l.H2, ws.d_hidden2.data(), ws.d_hidden1.data());
  silu_backward(ws.fw.pre1.data(), ws.fw.sig1.data(), ws.d_hidden1.data(), l.H1 * W);
  const T* emb = l.emb + blk * l.B * W;
  outer_accumulate(ws.d_hidden1.data(), l.H1, emb, l.B, acc + g.w1, l.B, scratch);
  bias_accumulate(ws.d_hidden1.data(), l.H1, acc + g.b1);
  if (g.d_emb) dense_rows(g.w1t, l.H1, l.B, l.H1, ws.d_hidden1.data(), g.d_emb + blk * l.B * W);
}

template <typename T>
void node_backward(const Layer<T>& l, const Backward<T>& g, int64_t n, BackwardWorkspace<T>& ws,
                   double* acc) {
  const int64_t K = l.K, C = l.C, KC = K * C, in_entries = l.K_in * C, width = C * W;
  const int64_t in0 = (l.l_in + 1) * C, per_head = C / l.H, gates_per_head = l.G / l.H;
  const T* d_total = g.d_total + n * KC;
  const T* total = g.total + n * KC;
  const T* pooled = g.pooled + n * l.H * in0;
  const T* q = l.q + n * KC;
  // The gates: gate = W0[g] . pooled[head of g].
  std::fill(ws.d_pooled.begin(), ws.d_pooled.end(), T(0));
  for (int64_t gate = 0; gate < l.G; ++gate) {
    const T d = g.d_gates[n * l.G + gate];
    const int64_t h = gate / gates_per_head;
    double* d_w0 = acc + g.w0 + gate * in0;
    for (int64_t i = 0; i < in0; ++i) {
      d_w0[i] += d * pooled[h * in0 + i];
      ws.d_pooled[h * in0 + i] += d * l.w0[gate * in0 + i];
    }
  }
  // <d alpha, alpha> per head, from the outputs: sum_e alpha_e d alpha_e.
  for (int64_t h = 0; h < l.H; ++h) {
    T s = 0;
    for (int64_t r = 0; r < K; ++r)
      for (int64_t c = h * per_head; c < (h + 1) * per_head; ++c)
        s += d_total[r * C + c] * total[r * C + c];
    for (int64_t i = 0; i < in0; ++i) s += ws.d_pooled[h * in0 + i] * pooled[h * in0 + i];
    ws.dot[h] = s;
  }
  std::fill(ws.d_q.begin(), ws.d_q.end(), T(0));
  double* d_x = acc + g.x;
  for (int64_t blk = l.ptr[n]; blk < l.ptr[n + 1]; ++blk) {
    const T* envelope = l.envelope + blk * W;
    bool live = false;
    for (int64_t e = 0; e < W; ++e) live |= envelope[e] > 0;
    if (!live) continue;
    block_messages(l, blk, ws.fw, ws.rotated.data());
    attention_backward(l, g, n, blk, ws);
    const T* msg = ws.fw.y.data();
    for (int64_t r = 0; r < K; ++r)  // d msg = alpha d total + d logit q; d q += d logit msg
      for (int64_t c = 0; c < C; ++c) {
        const T* __restrict__ alpha = ws.alpha.data() + (c / per_head) * W;
        const T* __restrict__ d_logit = ws.d_logit.data() + (c / per_head) * W;
        const T tc = d_total[r * C + c], qc = q[r * C + c];
        const T* __restrict__ m = msg + (r * C + c) * W;
        T* __restrict__ dm = ws.d_msg.data() + (r * C + c) * W;
        T* __restrict__ dq = ws.d_q.data() + (r * C + c) * W;
#pragma omp simd
        for (int64_t e = 0; e < W; ++e) {
          dm[e] = alpha[e] * tc + d_logit[e] * qc;
          dq[e] += d_logit[e] * m[e];
        }
      }
    // Into the edge frame, the transpose of the way back: J D_y(-b) J^T D_y(-a).
    const T* cos_a = ws.fw.tables.data();
    const T* sin_a = cos_a + K * W;
    const T* cos_b = sin_a + K * W;
    const T* sin_b = cos_b + K * W;
    T* dm = ws.d_msg.data();
    T* b = ws.fw.b.data();
    about_y(l.partner, K, C, cos_a, sin_a, T(-1), dm, b);
    sparse_rows(l.jt, K, K, b, dm, width);
    about_y(l.partner, K, C, cos_b, sin_b, T(-1), dm, b);
    sparse_rows(l.j, K, K, b, dm, width);
    maps_backward(l, g, ws, acc);
    radial_backward(l, g, blk, ws, acc);
    T* d_in = ws.d_in.data();
    if (l.l_in) {  // back to the global frame, the transpose of the way in
      sparse_rows(l.jt, K, K, d_in, b, width);
      about_y(l.partner, K, C, cos_b, sin_b, T(1), b, d_in);
      sparse_rows(l.j, K, K, d_in, b, width);
      about_y(l.partner, K, C, cos_a, sin_a, T(1), b, d_in);
    }
    const int64_t stride = padded(in_entries);  // scatter to the sources, edge by edge
    transpose_lanes(d_in, in_entries, ws.scratch.data(), stride);
    for (int64_t e = 0; e < W; ++e) {
      if (envelope[e] <= 0) continue;
      double* __restrict__ dx = d_x + l.src[blk * W + e] * in_entries;
      const T* __restrict__ from = ws.scratch.data() + e * stride;
#pragma omp simd
      for (int64_t i = 0; i < in_entries; ++i) dx[i] += from[i];
    }
  }
  for (int64_t i = 0; i < KC; ++i) g.d_q[n * KC + i] = lane_sum(ws.d_q.data() + i * W);
}

void check(const torch::Tensor& t, const char* name, torch::ScalarType dtype) {
  TORCH_CHECK(t.device().is_cpu(), "so2_attention: ", name, " must be on the CPU");
  TORCH_CHECK(t.is_contiguous(), "so2_attention: ", name, " must be contiguous");
  TORCH_CHECK(t.scalar_type() == dtype, "so2_attention: ", name, " must be ",
              c10::toString(dtype), ", got ", c10::toString(t.scalar_type()));
}

template <typename T>
Sparse<T> sparse(const torch::Tensor& ptr, const torch::Tensor& col, const torch::Tensor& val) {
  return {ptr.data_ptr<int64_t>(), col.data_ptr<int64_t>(), val.data_ptr<T>()};
}

// One layer's inputs, checked once and shared by both passes (the Python side builds one
// per layer call and keeps it for the backward pass).
struct LayerInputs {
  torch::Tensor x, q, ptr, src, vec, emb, envelope;
  std::vector<torch::Tensor> radial;  // w1, b1, w2, b2, w3, b3 (tied rows)
  torch::Tensor radial_row, w0;
  std::vector<torch::Tensor> blocks;
  torch::Tensor partner, order, j_ptr, j_col, j_val, jt_ptr, jt_col, jt_val;
  int64_t channels, heads, gates, lmax, l_in;
  double logit_scale;

  LayerInputs(torch::Tensor x, torch::Tensor q, torch::Tensor ptr, torch::Tensor src,
              torch::Tensor vec, torch::Tensor emb, torch::Tensor envelope,
              std::vector<torch::Tensor> radial, torch::Tensor radial_row, torch::Tensor w0,
              std::vector<torch::Tensor> blocks, torch::Tensor partner, torch::Tensor order,
              torch::Tensor j_ptr, torch::Tensor j_col, torch::Tensor j_val, torch::Tensor jt_ptr,
              torch::Tensor jt_col, torch::Tensor jt_val, int64_t channels, int64_t heads,
              int64_t gates, int64_t lmax, int64_t l_in, double logit_scale)
      : x(x), q(q), ptr(ptr), src(src), vec(vec), emb(emb), envelope(envelope), radial(radial),
        radial_row(radial_row), w0(w0), blocks(blocks), partner(partner), order(order),
        j_ptr(j_ptr), j_col(j_col), j_val(j_val), jt_ptr(jt_ptr), jt_col(jt_col), jt_val(jt_val),
        channels(channels), heads(heads), gates(gates), lmax(lmax), l_in(l_in),
        logit_scale(logit_scale) {
    validate();
  }

  int64_t nodes() const { return ptr.numel() - 1; }
  int64_t coefficients() const { return (lmax + 1) * (lmax + 1); }
  int64_t order0_inputs() const { return (l_in + 1) * channels; }

  void validate() const {
    const auto dtype = x.scalar_type();
    for (auto [t, name] : {std::pair{&x, "x"}, {&q, "q"}, {&vec, "vec"}, {&emb, "emb"},
                           {&envelope, "envelope"}, {&w0, "w0"}, {&j_val, "j_val"},
                           {&jt_val, "jt_val"}})
      check(*t, name, dtype);
    for (auto [t, name] :
         {std::pair{&ptr, "ptr"}, {&src, "src"}, {&radial_row, "radial_row"},
          {&partner, "partner"}, {&order, "order"}, {&j_ptr, "j_ptr"}, {&j_col, "j_col"},
          {&jt_ptr, "jt_ptr"}, {&jt_col, "jt_col"}})
      check(*t, name, torch::kLong);
    TORCH_CHECK(static_cast<int64_t>(blocks.size()) == l_in, "so2_attention: expected ", l_in,
                " blocks, got ", blocks.size());
    for (auto& b : blocks) check(b, "blocks", dtype);
    TORCH_CHECK(radial.size() == 6, "so2_attention: expected 6 radial tensors, got ",
                radial.size());
    for (auto& r : radial) check(r, "radial", dtype);
    const int64_t N = nodes(), K = coefficients(), blocks_ = src.size(0);
    TORCH_CHECK(l_in == 0 || l_in == lmax, "so2_attention: l_in must be 0 or lmax");
    TORCH_CHECK(lmax < 16, "so2_attention: lmax must be below 16");
    TORCH_CHECK(heads > 0 && channels % heads == 0 && gates % heads == 0,
                "so2_attention: channels and gates must split evenly between heads");
    TORCH_CHECK(src.dim() == 2 && src.size(1) == W && envelope.sizes() == src.sizes(),
                "so2_attention: src and envelope must be (blocks, ", W, ")");
    TORCH_CHECK(vec.dim() == 3 && vec.size(0) == blocks_ && vec.size(1) == 3 &&
                    vec.size(2) == W && emb.dim() == 3 && emb.size(0) == blocks_ &&
                    emb.size(2) == W,
                "so2_attention: vec must be (blocks, 3, ", W, "), emb (blocks, B, ", W, ")");
    TORCH_CHECK(partner.numel() == K && order.numel() == K,
                "so2_attention: partner and order must have (lmax + 1)^2 entries");
    const int64_t K_in = l_in ? K : 1, in0 = order0_inputs();
    TORCH_CHECK(x.dim() == 2 && x.size(1) == K_in * channels,
                "so2_attention: x must be (N_src, ", K_in * channels, "), got ", x.sizes());
    TORCH_CHECK(q.dim() == 2 && q.size(0) == N && q.size(1) == K * channels,
                "so2_attention: q must be (", N, ", ", K * channels, "), got ", q.sizes());
    TORCH_CHECK(ptr.numel() > 0 && ptr[0].item<int64_t>() == 0 &&
                    ptr[N].item<int64_t>() == blocks_,
                "so2_attention: ptr must run from 0 to the number of blocks, ", blocks_);
    TORCH_CHECK(blocks_ == 0 || (src.min().item<int64_t>() >= 0 &&
                                 src.max().item<int64_t>() < x.size(0)),
                "so2_attention: src must index the ", x.size(0), " rows of x");
    TORCH_CHECK(w0.dim() == 2 && w0.size(0) == gates + (lmax + 1) * channels &&
                    w0.size(1) == in0,
                "so2_attention: w0 must be (", gates + (lmax + 1) * channels, ", ", in0,
                "), got ", w0.sizes());
    for (int64_t m = 1; m <= l_in; ++m) {
      const int64_t rows = 2 * (lmax - m + 1) * channels;
      TORCH_CHECK(blocks[m - 1].dim() == 2 && blocks[m - 1].size(0) == rows &&
                      blocks[m - 1].size(1) == rows,
                  "so2_attention: block ", m, " must be (", rows, ", ", rows, "), got ",
                  blocks[m - 1].sizes());
    }
    TORCH_CHECK(radial[0].dim() == 2 && radial[0].size(1) == emb.size(1) &&
                    radial[2].size(1) == radial[0].size(0) &&
                    radial[4].size(1) == radial[2].size(0) &&
                    radial_row.numel() == K_in * channels &&
                    radial_row.min().item<int64_t>() >= 0 &&
                    radial_row.max().item<int64_t>() < radial[4].size(0),
                "so2_attention: the radial MLP's shapes do not chain from emb to radial_row");
  }

  template <typename T>
  Layer<T> layer() const {
    Layer<T> l;
    l.x = x.data_ptr<T>();
    l.q = q.data_ptr<T>();
    l.ptr = ptr.data_ptr<int64_t>();
    l.src = src.data_ptr<int64_t>();
    l.vec = vec.data_ptr<T>();
    l.emb = emb.data_ptr<T>();
    l.envelope = envelope.data_ptr<T>();
    l.w1 = radial[0].data_ptr<T>();
    l.b1 = radial[1].data_ptr<T>();
    l.w2 = radial[2].data_ptr<T>();
    l.b2 = radial[3].data_ptr<T>();
    l.w3 = radial[4].data_ptr<T>();
    l.b3 = radial[5].data_ptr<T>();
    l.radial_row = radial_row.data_ptr<int64_t>();
    l.w0 = w0.data_ptr<T>();
    for (auto& b : blocks) l.blocks.push_back(b.data_ptr<T>());
    l.partner = partner.data_ptr<int64_t>();
    l.order = order.data_ptr<int64_t>();
    l.j = sparse<T>(j_ptr, j_col, j_val);
    l.jt = sparse<T>(jt_ptr, jt_col, jt_val);
    l.K = coefficients();
    l.K_in = l_in ? l.K : 1;
    l.C = channels;
    l.H = heads;
    l.G = gates;
    l.B = emb.size(1);
    l.H1 = radial[0].size(0);
    l.H2 = radial[2].size(0);
    l.R = radial[4].size(0);
    l.lmax = lmax;
    l.l_in = l_in;
    l.logit_scale = static_cast<T>(logit_scale);
    return l;
  }
};

}  // namespace

// Message sums (N, K C), gate sums (N, G), and what the backward pass needs: the log
// normaliser (N, H) and the pooled order-0 inputs (N, H (l_in + 1) C) of each node.
std::vector<torch::Tensor> forward(const LayerInputs& in) {
  const int64_t N = in.nodes();
  auto total = torch::empty({N, in.coefficients() * in.channels}, in.x.options());
  auto gate_sums = torch::empty({N, in.gates}, in.x.options());
  auto softmax = torch::empty({N, in.heads, 2}, in.x.options());
  auto pooled = torch::empty({N, in.heads * in.order0_inputs()}, in.x.options());
  AT_DISPATCH_FLOATING_TYPES(in.x.scalar_type(), "so2_attention", [&] {
    Layer<scalar_t> l = in.layer<scalar_t>();
    l.total = total.data_ptr<scalar_t>();
    l.gates = gate_sums.data_ptr<scalar_t>();
    l.softmax = softmax.data_ptr<scalar_t>();
    l.pooled = pooled.data_ptr<scalar_t>();
    at::parallel_for(0, N, 16, [&](int64_t begin, int64_t end) {
      Workspace<scalar_t> ws(l);
      for (int64_t n = begin; n < end; ++n) node_attention(l, n, ws);
    });
  });
  return {total, gate_sums, softmax, pooled};
}

// Gradients of x, q, emb (an undefined tensor unless `emb_gradient`), the six radial
// tensors, W0 and each block, from those of the message and gate sums and the forward's
// four outputs.
std::vector<torch::Tensor> backward(const LayerInputs& in, torch::Tensor d_total,
                                    torch::Tensor d_gates, torch::Tensor total,
                                    torch::Tensor softmax, torch::Tensor pooled,
                                    bool emb_gradient) {
  const auto dtype = in.x.scalar_type();
  for (auto [t, name] : {std::pair{&d_total, "d_total"}, {&d_gates, "d_gates"},
                         {&total, "total"}, {&softmax, "softmax"}, {&pooled, "pooled"}})
    check(*t, name, dtype);
  const int64_t N = in.nodes(), KC = in.coefficients() * in.channels;
  TORCH_CHECK(d_total.sizes() == total.sizes() && total.size(0) == N && total.size(1) == KC &&
                  d_gates.size(0) == N && d_gates.size(1) == in.gates &&
                  softmax.size(0) == N && softmax.size(1) == in.heads &&
                  softmax.size(2) == 2 && pooled.size(0) == N &&
                  pooled.size(1) == in.heads * in.order0_inputs(),
              "so2_attention: the gradients and saved outputs do not match the layer");
  // Transposed weights, so that the backward products run as the forward's do.
  std::vector<torch::Tensor> transposed{
      in.w0.slice(0, in.gates).t().contiguous(), in.radial[0].t().contiguous(),
      in.radial[2].t().contiguous(), in.radial[4].t().contiguous()};
  for (auto& b : in.blocks) transposed.push_back(b.t().contiguous());
  // Each thread's gradient buffer: source features, then the weights in argument order.
  std::vector<torch::Tensor> shapes{in.x, in.radial[0], in.radial[1], in.radial[2], in.radial[3],
                                    in.radial[4], in.radial[5], in.w0};
  for (auto& b : in.blocks) shapes.push_back(b);
  std::vector<int64_t> offsets{0};
  for (auto& t : shapes) offsets.push_back(offsets.back() + t.numel());
  const int64_t threads = at::get_num_threads();
  auto per_thread = torch::zeros({threads, offsets.back()}, in.x.options().dtype(torch::kDouble));
  auto d_q = torch::empty_like(in.q);
  auto d_emb = emb_gradient ? torch::zeros_like(in.emb) : torch::Tensor();
  AT_DISPATCH_FLOATING_TYPES(dtype, "so2_attention_backward", [&] {
    const Layer<scalar_t> l = in.layer<scalar_t>();
    Backward<scalar_t> g;
    g.d_total = d_total.data_ptr<scalar_t>();
    g.d_gates = d_gates.data_ptr<scalar_t>();
    g.total = total.data_ptr<scalar_t>();
    g.softmax = softmax.data_ptr<scalar_t>();
    g.pooled = pooled.data_ptr<scalar_t>();
    g.w0t = transposed[0].data_ptr<scalar_t>();
    g.w1t = transposed[1].data_ptr<scalar_t>();
    g.w2t = transposed[2].data_ptr<scalar_t>();
    g.w3t = transposed[3].data_ptr<scalar_t>();
    for (size_t m = 4; m < transposed.size(); ++m)
      g.blocks_t.push_back(transposed[m].data_ptr<scalar_t>());
    g.d_q = d_q.data_ptr<scalar_t>();
    g.d_emb = emb_gradient ? d_emb.data_ptr<scalar_t>() : nullptr;
    g.x = offsets[0];
    g.w1 = offsets[1];
    g.b1 = offsets[2];
    g.w2 = offsets[3];
    g.b2 = offsets[4];
    g.w3 = offsets[5];
    g.b3 = offsets[6];
    g.w0 = offsets[7];
    for (size_t m = 8; m + 1 < offsets.size(); ++m) g.blocks.push_back(offsets[m]);
    g.size = offsets.back();
    double* buffers = per_thread.data_ptr<double>();
    at::parallel_for(0, N, 16, [&](int64_t begin, int64_t end) {
      BackwardWorkspace<scalar_t> ws(l);
      double* acc = buffers + at::get_thread_num() * g.size;
      for (int64_t n = begin; n < end; ++n) node_backward(l, g, n, ws, acc);
    });
  });
  auto summed = per_thread.sum(0);
  std::vector<torch::Tensor> grads;
  for (size_t k = 0; k < shapes.size(); ++k) {
    auto grad = summed.slice(0, offsets[k], offsets[k + 1]).view(shapes[k].sizes()).to(dtype);
    grads.push_back(grad);
    if (k == 0) {
      grads.push_back(d_q);
      grads.push_back(d_emb);
    }
  }
  return grads;  // x, q, emb, w1, b1, w2, b2, w3, b3, w0, blocks...
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  pybind11::class_<LayerInputs>(m, "LayerInputs")
      .def(pybind11::init<torch::Tensor, torch::Tensor, torch::Tensor, torch::Tensor,
                          torch::Tensor, torch::Tensor, torch::Tensor, std::vector<torch::Tensor>,
                          torch::Tensor, torch::Tensor, std::vector<torch::Tensor>,
                          torch::Tensor, torch::Tensor, torch::Tensor, torch::Tensor,
                          torch::Tensor, torch::Tensor, torch::Tensor, torch::Tensor, int64_t,
                          int64_t, int64_t, int64_t, int64_t, double>());
  m.def("forward", &forward, "Fused SO(2) attention layer: message and gate sums");
  m.def("backward", &backward, "Gradients of the fused SO(2) attention layer");
}
