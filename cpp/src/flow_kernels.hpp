// The fused kernels of the flow for small signal-free plants, and the choice between them and
// the general path (TaylorFlow::select_kernels): one place that says which plant takes which code.
//
// Private to flow_taylor.cpp, which includes it once: the kernels are members of TaylorFlow that use its
// workspace. Each computes exactly the operations of the general path (extend_x_n and
// expand_potentials_n) in the same order, with the state in registers, so their coefficients
// are the same bits (tests/cpp/test_flow.cpp checks it; the NEUROSPIKE_GENERAL_PATH build runs
// every test on the general path alone).
#pragma once

namespace neurospike {

namespace {

// Two rows of dot<N> at once: lane l of the result is sum_j col_j[l] x_j, col_j at
// c + j * stride, each x_j given in both lanes.
template <int N>
inline simd::V2 dot2(const double* c, int stride, const simd::V2* xs) {
  using simd::load2;
  auto col = [&](int j) { return load2(c + j * stride) * xs[j]; };
  if constexpr (N == 2) {
    return col(0) + col(1);
  } else {
    static_assert(N == 4, "two-lane kernels have 2 or 4 states");
    return (col(0) + col(1)) + (col(2) + col(3));
  }
}

}  // namespace

void TaylorFlow::select_kernels() {
  switch (n_) {
    case 1: extend_ = &TaylorFlow::extend_x_n<1>; expand_xi_ = &TaylorFlow::expand_potentials_n<1>; break;
    case 2: extend_ = &TaylorFlow::extend_x_n<2>; expand_xi_ = &TaylorFlow::expand_potentials_n<2>; break;
    case 3: extend_ = &TaylorFlow::extend_x_n<3>; expand_xi_ = &TaylorFlow::expand_potentials_n<3>; break;
    case 4: extend_ = &TaylorFlow::extend_x_n<4>; expand_xi_ = &TaylorFlow::expand_potentials_n<4>; break;
    default: extend_ = &TaylorFlow::extend_x_gemv; expand_xi_ = &TaylorFlow::expand_potentials_n<0>; break;
  }
  if (!signals_) {
    const Eigen::Index P = 2 * K_pairs_;
    if (P == 2) {
      switch (n_) {
        case 1: expand_fast_ = &TaylorFlow::expand_fast_n<1, 2>; break;
        case 2: expand_fast_ = &TaylorFlow::expand_pairs_n<2, 2>; break;
        case 3: expand_fast_ = &TaylorFlow::expand_fast_n<3, 2>; break;
        case 4: expand_fast_ = &TaylorFlow::expand_pairs_n<4, 2>; break;
        default: break;
      }
    } else if (P == 4) {
      switch (n_) {
        case 1: expand_fast_ = &TaylorFlow::expand_fast_n<1, 4>; break;
        case 2: expand_fast_ = &TaylorFlow::expand_pairs_n<2, 4>; break;
        case 3: expand_fast_ = &TaylorFlow::expand_fast_n<3, 4>; break;
        case 4: expand_fast_ = &TaylorFlow::expand_pairs_n<4, 4>; break;
        default: break;
      }
    }
  }
  switch (dim_) {
    case 3: evaluate_ = &TaylorFlow::evaluate_n<3>; break;
    case 4: evaluate_ = &TaylorFlow::evaluate_n<4>; break;
    case 5: evaluate_ = &TaylorFlow::evaluate_n<5>; break;
    case 6: evaluate_ = &TaylorFlow::evaluate_n<6>; break;
    case 7: evaluate_ = &TaylorFlow::evaluate_n<7>; break;
    case 8: evaluate_ = &TaylorFlow::evaluate_n<8>; break;
    default: break;
  }
#ifdef NEUROSPIKE_GENERAL_PATH
  // The build switch of CMake's NEUROSPIKE_GENERAL_PATH: every plant takes the general
  // kernels, so that the whole test suite can check them as it checks the fast ones.
  extend_ = &TaylorFlow::extend_x_gemv;
  expand_xi_ = &TaylorFlow::expand_potentials_n<0>;
  expand_fast_ = nullptr;
  evaluate_ = nullptr;
#endif
}

template <int N, int P>
void TaylorFlow::expand_fast_n(const std::int8_t* sign) {
  // The same recurrences and operations as extend_x_n and expand_potentials_n (so the same
  // coefficients, bit for bit) for signal-free systems of N states and P = 2K potentials, with
  // the state carried in registers from order to order: the loop is bound by the latency of
  // its dependency chains, and a round trip through memory per order lengthens them.
  constexpr int kW = P / 2;  // at most one watched output per pair
  const int nw = static_cast<int>(nw_);
  double* K = K_.data();
  double x[N], xi[P], y[kW] = {}, dr[P], mu[P];
  int src[P];
  double peak_x = 0.0, peak_xi = 0.0;
  for (int i = 0; i < N; ++i) {
    x[i] = K[i];
    peak_x = std::max(peak_x, std::abs(x[i]));
  }
  for (int q = 0; q < P; ++q) {
    xi[q] = K[N + q];
    peak_xi = std::max(peak_xi, std::abs(xi[q]));
    mu[q] = mu_[static_cast<std::size_t>(q)];
    src[q] = src_[static_cast<std::size_t>(q)];
    const std::int8_t sg = sign[src[q]];
    dr[q] = ((q % 2 == 0) ? (sg > 0 ? 1.0 : 0.0) : (sg < 0 ? -1.0 : 0.0)) * xinv_[static_cast<std::size_t>(q)];
  }
  for (int w = 0; w < nw; ++w) y[w] = Y_(0, w);
  const double* A = At_.data();
  const double* Cw = Cw_rows_.data();
  double* Y = Y_.data();
  bool x_done = false;
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    const double hm = h_ * kInv.v[m];
    double* cur = K + static_cast<Eigen::Index>(m) * dim_;
    double size_xi = 0.0;
    for (int q = 0; q < P; ++q) {  // uses y_{m-1}: before the outputs move to order m
      xi[q] = hm * (-mu[q] * xi[q] + dr[q] * y[src[q]]);
      cur[N + q] = xi[q];
      size_xi = std::max(size_xi, std::abs(xi[q]));
    }
    double t[N];
    for (int i = 0; i < N; ++i) {
      t[i] = dot<N>(A + i * N, x, N);
    }
    double size_x = 0.0;
    for (int i = 0; i < N; ++i) {
      x[i] = hm * t[i];
      cur[i] = x[i];
      size_x = std::max(size_x, std::abs(x[i]));
    }
    for (int w = 0; w < nw; ++w) {
      y[w] = dot<N>(Cw + w * N, x, N);
      Y[w * (kMaxOrder + 1) + m] = y[w];
    }
    if (!x_done) {
      peak_x = std::max(peak_x, size_x);
      if (size_x <= kNegligible * peak_x) x_done = true;  // min_order is 1 without signals
    }
    peak_xi = std::max(peak_xi, size_xi);
    if (x_done && size_xi <= kNegligible * peak_xi) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  x_pending_ = false;
  finish_expansion(m);
}

template <int N, int P>
void TaylorFlow::expand_pairs_n(const std::int8_t* sign) {
  // expand_fast_n for an even number of states, with two states, two potentials and the two
  // watched outputs per SSE2/NEON instruction (see simd.hpp). Each lane computes the same
  // sums in the same order as the scalar kernel, so the coefficients are the same bits.
  using simd::V2;
  static_assert(N % 2 == 0 && (P == 2 || P == 4), "two lanes per register");
  constexpr int kX = N / 2, kXi = P / 2;
  const int nw = static_cast<int>(nw_);
  double* K = K_.data();
  V2 x[kX], xi[kXi], dr[kXi], neg_mu[kXi];
  V2 peak_x2 = {0.0, 0.0}, peak_xi2 = {0.0, 0.0};
  for (int i = 0; i < kX; ++i) {
    x[i] = simd::load2(K + 2 * i);
    peak_x2 = simd::max2(peak_x2, simd::abs2(x[i]));
  }
  int src[kXi];  // the watched output driving potential pair q (both of its neurons)
  for (int q = 0; q < kXi; ++q) {
    xi[q] = simd::load2(K + N + 2 * q);
    peak_xi2 = simd::max2(peak_xi2, simd::abs2(xi[q]));
    neg_mu[q] = V2{-mu_[static_cast<std::size_t>(2 * q)], -mu_[static_cast<std::size_t>(2 * q + 1)]};
    src[q] = src_[static_cast<std::size_t>(2 * q)];
    const std::int8_t sg = sign[src[q]];
    dr[q] = V2{sg > 0 ? 1.0 : 0.0, sg < 0 ? -1.0 : 0.0} *
            V2{xinv_[static_cast<std::size_t>(2 * q)], xinv_[static_cast<std::size_t>(2 * q + 1)]};
  }
  double peak_x = simd::hmax(peak_x2), peak_xi = simd::hmax(peak_xi2);
  V2 y = {Y_(0, 0), nw > 1 ? Y_(0, 1) : 0.0};
  const double* A = Acm_.data();  // column j of A in A[j * N ...]
  const double* Cw = Cw_pairs_.data();  // column j of the watched rows in Cw[2 j], [2 j + 1]
  double* Y = Y_.data();
  V2 xs[N];  // x_j in both lanes: splatted once per order, for C x_m and then A x_m
  for (int j = 0; j < N; ++j) xs[j] = simd::splat(x[j / 2][j % 2]);
  bool x_done = false;
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    const double hm1 = h_ * kInv.v[m];
    const V2 hm = simd::splat(hm1);
    double* cur = K + static_cast<Eigen::Index>(m) * dim_;
    V2 size_xi2 = {0.0, 0.0};
    for (int q = 0; q < kXi; ++q) {  // uses y_{m-1}: before the outputs move to order m
      // -mu xi + dr y: (-mu) xi rounds as -(mu xi), so the bits match the scalar kernel.
      xi[q] = hm * (neg_mu[q] * xi[q] + dr[q] * simd::splat(y[src[q]]));
      simd::store2(cur + N + 2 * q, xi[q]);
      size_xi2 = simd::max2(size_xi2, simd::abs2(xi[q]));
    }
    // A x and C x column by column, in the tree order of dot<N> in each lane.
    V2 t[kX];
    for (int i = 0; i < kX; ++i) t[i] = dot2<N>(A + 2 * i, N, xs);
    V2 size_x2 = {0.0, 0.0};
    for (int i = 0; i < kX; ++i) {
      x[i] = hm * t[i];
      simd::store2(cur + 2 * i, x[i]);
      size_x2 = simd::max2(size_x2, simd::abs2(x[i]));
    }
    for (int j = 0; j < N; ++j) xs[j] = simd::splat(x[j / 2][j % 2]);
    y = dot2<N>(Cw, 2, xs);
    Y[m] = y[0];
    if (nw > 1) Y[(kMaxOrder + 1) + m] = y[1];
    if (!x_done) {
      const double size_x = simd::hmax(size_x2);
      peak_x = std::max(peak_x, size_x);
      if (size_x <= kNegligible * peak_x) x_done = true;  // min_order is 1 without signals
    }
    const double size_xi = simd::hmax(size_xi2);
    peak_xi = std::max(peak_xi, size_xi);
    if (x_done && size_xi <= kNegligible * peak_xi) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  x_pending_ = false;
  finish_expansion(m);
}

template <int D>
void TaylorFlow::evaluate_n(double tau, double* z) const {
  // Horner as in evaluate, with z in registers (two components per SSE2/NEON instruction):
  // through memory, each order would wait on a store and a reload of z.
  using simd::V2;
  constexpr int kPairs = D / 2;
  const V2 t2 = simd::splat(tau);
  const double* kp = coeff(order_);
  V2 acc[kPairs > 0 ? kPairs : 1];
  double last = 0.0;
  for (int i = 0; i < kPairs; ++i) acc[i] = simd::load2(kp + 2 * i);
  if (D % 2) last = kp[D - 1];
  for (int m = order_ - 1; m >= 0; --m) {
    const double* km = coeff(m);
    for (int i = 0; i < kPairs; ++i) acc[i] = acc[i] * t2 + simd::load2(km + 2 * i);
    if (D % 2) last = last * tau + km[D - 1];
  }
  for (int i = 0; i < kPairs; ++i) simd::store2(z + 2 * i, acc[i]);
  if (D % 2) z[D - 1] = last;
}

}  // namespace neurospike
