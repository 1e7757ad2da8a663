// The Taylor flow (see flow_taylor.hpp).
#include "flow_taylor.hpp"

#include "neurospike/balance.hpp"

#include "flow_rules.hpp"
#include "simd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace neurospike {

namespace {

using namespace flow_rules;

double inf_norm(const double* v, Eigen::Index n) {
  double s = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) s = std::max(s, std::abs(v[i]));
  return s;
}

}  // namespace

}  // namespace neurospike

// The fused small-plant kernels and the choice of kernels, after the helpers they share with
// the general path (kInv, kNegligible, dot<N> of flow_rules.hpp).
#include "flow_kernels.hpp"

namespace neurospike {

TaylorFlow::TaylorFlow(const System& system) : Flow(system, FlowMethod::Taylor) {
  const Eigen::Index nw = nw_;
  select_kernels();
  // The expansion runs in the balanced coordinates z = S z~ (S a diagonal of powers of two,
  // so the change is exact); z crosses the interface in the caller's coordinates.
  isc_.assign(static_cast<std::size_t>(dim_), 1.0);
  {
    const std::vector<int> e = balance_exponents(system);
    for (std::size_t i = 0; i < e.size(); ++i)
      if (e[i] != 0) {
        scaled_ = true;
        sc_[i] = std::ldexp(1.0, e[i]);
        isc_[i] = std::ldexp(1.0, -e[i]);
      }
  }
  As_ = system.A;
  for (Eigen::Index i = 0; i < n_; ++i)
    for (Eigen::Index j = 0; j < n_; ++j) As_(i, j) *= sc_[static_cast<std::size_t>(j)] * isc_[static_cast<std::size_t>(i)];
  Cw_.resize(nw, n_);
  row_norm_C_.resize(static_cast<std::size_t>(nw));
  for (Eigen::Index w = 0; w < nw; ++w) {
    Cw_.row(w) = system.C.row(watched_[static_cast<std::size_t>(w)]);
    for (Eigen::Index j = 0; j < n_; ++j) Cw_(w, j) *= sc_[static_cast<std::size_t>(j)];
    row_norm_C_[static_cast<std::size_t>(w)] = Cw_.row(w).cwiseAbs().sum();
  }
  normA_ = As_.cwiseAbs().rowwise().sum().maxCoeff();
  At_.resize(static_cast<std::size_t>(n_ * n_));
  for (Eigen::Index i = 0; i < n_; ++i)
    for (Eigen::Index j = 0; j < n_; ++j) At_[static_cast<std::size_t>(i * n_ + j)] = As_(i, j);
  Acm_.resize(static_cast<std::size_t>(n_ * n_));
  for (Eigen::Index j = 0; j < n_; ++j)
    for (Eigen::Index i = 0; i < n_; ++i) Acm_[static_cast<std::size_t>(j * n_ + i)] = As_(i, j);
  Cw_pairs_.assign(static_cast<std::size_t>(2 * n_), 0.0);
  for (Eigen::Index w = 0; w < std::min<Eigen::Index>(nw, 2); ++w)
    for (Eigen::Index j = 0; j < n_; ++j) Cw_pairs_[static_cast<std::size_t>(2 * j + w)] = Cw_(w, j);
  Cw_rows_.resize(static_cast<std::size_t>(nw * n_));
  for (Eigen::Index w = 0; w < nw; ++w)
    for (Eigen::Index j = 0; j < n_; ++j) Cw_rows_[static_cast<std::size_t>(w * n_ + j)] = Cw_(w, j);
  ev0_ = Eigen::VectorXd::Zero(n_);
  ev1_ = Eigen::VectorXd::Zero(n_);
  v0_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  v1_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  for (Eigen::Index k = 0; k < K_pairs_; ++k)
    for (int l = 0; l < 2; ++l) {
      const std::size_t q = static_cast<std::size_t>(n_ + 2 * k + l);
      delta_.push_back(system.pairs[static_cast<std::size_t>(k)].delta[l] * isc_[q]);  // scaled
      xinv_.push_back(isc_[q]);
      min_delta_ = std::min(min_delta_, delta_.back());
    }
  drive_.assign(static_cast<std::size_t>(2 * K_pairs_), 0.0);
  xmag_.assign(kMaxOrder + 1, 0.0);
  CA_abs_.assign(static_cast<std::size_t>(nw * n_), 0.0);
  for (Eigen::Index w = 0; w < nw; ++w)
    for (Eigen::Index j = 0; j < n_; ++j) {
      double s = 0.0;
      for (Eigen::Index i = 0; i < n_; ++i) s += std::abs(Cw_(w, i)) * std::abs(As_(i, j));
      CA_abs_[static_cast<std::size_t>(w * n_ + j)] = s;
    }
  U_.setZero(n_, kMaxOrder + 1);
  y_m_.setZero(nw);
  set_piece(0.0);
}

void TaylorFlow::set_piece_impl(double t) {
  if (signals_) {
    if (!sys_->disturbance.empty()) {
      sys_->disturbance.value_and_slope(sys_->disturbance.piece(t), t, v0_, v1_);
      ev0_.noalias() = sys_->E * v0_;
      ev1_.noalias() = sys_->E * v1_;
      for (Eigen::Index i = 0; i < n_; ++i) {
        ev0_[i] *= isc_[static_cast<std::size_t>(i)];
        ev1_[i] *= isc_[static_cast<std::size_t>(i)];
      }
      ev0_norm_ = ev0_.cwiseAbs().maxCoeff();
      ev1_norm_ = ev1_.cwiseAbs().maxCoeff();
    }
  }
  // ||M||_inf of the augmented matrix [M b; 0 0], row by row.
  double norm = 0.0;
  for (Eigen::Index i = 0; i < n_; ++i)
    norm = std::max(norm, As_.row(i).cwiseAbs().sum() + std::abs(ev0_[i]) + std::abs(ev1_[i]));
  for (Eigen::Index k = 0; k < K_pairs_; ++k) {
    const NeuronPair& p = sys_->pairs[static_cast<std::size_t>(k)];
    const int o = p.output;
    const double yrow = row_norm_C_[static_cast<std::size_t>(pair_watch_[static_cast<std::size_t>(k)])] +
                        std::abs(w0_[o]) + std::abs(w1_[o]);
    for (int l = 0; l < 2; ++l)
      norm = std::max(norm, p.mu[l] + yrow * isc_[static_cast<std::size_t>(n_ + 2 * k + l)]);
  }
  if (signals_) norm = std::max(norm, 1.0);
  max_step_ = norm > 0.0 ? 1.0 / norm : std::numeric_limits<double>::infinity();
}

double TaylorFlow::output_noise(int w, int m) const {
  const int o = watched_[static_cast<std::size_t>(w)];
  double mag = row_norm_C_[static_cast<std::size_t>(w)] * xmag_[static_cast<std::size_t>(m)];
  if (signals_) {
    if (m == 0) mag += std::abs(w0_[o]) + std::abs(w1_[o] * K_(dim_ - 1, 0));
    if (m == 1) mag += std::abs(w1_[o]) * h_;
  }
  return kSignificance * mag;
}

void TaylorFlow::magnitudes_to(int m) {
  // U_m = (h/m) (|A| U_{m-1} + the affine terms' magnitudes), U_0 = |x|: a componentwise
  // bound of |K_m[x]| and of the magnitudes summed to form it.
  const double* z = K_.data();
  if (u_order_ < 0) {
    for (Eigen::Index j = 0; j < n_; ++j) U_(j, 0) = std::abs(z[j]);
    u_order_ = 0;
  }
  const double c0 = signals_ ? std::abs(z[dim_ - 1]) : 0.0;
  for (int q = u_order_ + 1; q <= m; ++q) {
    const double hm = h_ * kInv.v[q];
    for (Eigen::Index i = 0; i < n_; ++i) {
      double s = 0.0;
      for (Eigen::Index j = 0; j < n_; ++j) s += std::abs(As_(i, j)) * U_(j, q - 1);
      if (signals_ && q == 1) s += std::abs(ev0_[i]) + std::abs(ev1_[i]) * c0;
      if (signals_ && q == 2) s += std::abs(ev1_[i]) * h_;
      U_(i, q) = hm * s;
    }
  }
  u_order_ = std::max(u_order_, m);
}

double TaylorFlow::output_noise_exact(int w, int m) {
  const int o = watched_[static_cast<std::size_t>(w)];
  const double* z = K_.data();
  const std::size_t wi = static_cast<std::size_t>(w);
  double mag = 0.0;
  if (m == 0) {
    for (Eigen::Index j = 0; j < n_; ++j) mag += std::abs(Cw_(w, j)) * std::abs(z[j]);
    if (signals_) mag += std::abs(w0_[o]) + std::abs(w1_[o] * z[dim_ - 1]);
  } else if (m == 1 && !signals_) {
    // |C_w| |A| |x| h, from the row |C_w| |A| formed once.
    const double* ca = CA_abs_.data() + wi * static_cast<std::size_t>(n_);
    for (Eigen::Index j = 0; j < n_; ++j) mag += ca[j] * std::abs(z[j]);
    mag *= h_;
  } else {
    magnitudes_to(m);
    for (Eigen::Index j = 0; j < n_; ++j) mag += std::abs(Cw_(w, j)) * U_(j, m);
    if (signals_ && m == 1) mag += std::abs(w1_[o]) * h_;
  }
  return kSignificance * mag;
}

template <int N>
double TaylorFlow::extend_x_n(int m) {
  // K_m[x] = (h/m) (A K_{m-1}[x] + affine terms), the affine terms only at orders 1 and 2.
  // N > 0 is the state dimension known at compile time: the small plants that dominate use
  // fully unrolled loops; N = 0 is the general case.
  const Eigen::Index n = (N > 0) ? N : n_;
  const double hm = h_ * kInv.v[m];
  const double* prev = coeff(m - 1);
  double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_;
  const double* At = At_.data();  // row-major copy of A: row i is contiguous
  double extra_mag = 0.0;
  double size = 0.0;
  if (signals_ && m <= 2) {
    const double c_prev = prev[dim_ - 1];
    for (Eigen::Index i = 0; i < n; ++i) {
      double s = dot<N>(At + i * n, prev, n);
      s += (m == 1) ? ev0_[i] + ev1_[i] * c_prev : ev1_[i] * c_prev;
      cur[i] = hm * s;
      size = std::max(size, std::abs(cur[i]));
    }
    extra_mag = (m == 1) ? ev0_norm_ + ev1_norm_ * std::abs(c_prev) : ev1_norm_ * std::abs(c_prev);
  } else {
    for (Eigen::Index i = 0; i < n; ++i) {
      const double s = dot<N>(At + i * n, prev, n);
      cur[i] = hm * s;
      size = std::max(size, std::abs(cur[i]));
    }
  }
  extend_x_tail(m, extra_mag);
  // Watched outputs at this order.
  const Eigen::Index nw = nw_;
  const double* Cw = Cw_rows_.data();
  double* Ym = Y_.data() + m;  // Y_ is (kMaxOrder + 1) x nw, column-major
  for (Eigen::Index w = 0; w < nw; ++w) {
    double y = dot<N>(Cw + w * n, cur, n);
    if (signals_ && m == 1) y += w1_[watched_[static_cast<std::size_t>(w)]] * h_;
    Ym[w * (kMaxOrder + 1)] = y;
  }
  return size;
}

double TaylorFlow::extend_x_gemv(int m) {
  // extend_x_n for n > 4: A K_{m-1}[x] and C_w K_m[x] as Eigen matrix-vector products, whose
  // blocked, vectorised sums keep several independent accumulators in flight instead of one
  // scalar chain per row (the general loop is bound by the latency of its additions).
  const Eigen::Index n = n_;
  const double hm = h_ * kInv.v[m];
  const double* prev = coeff(m - 1);
  double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_;
  Eigen::Map<Eigen::VectorXd> x(cur, n);
  x.noalias() = As_ * Eigen::Map<const Eigen::VectorXd>(prev, n);
  double extra_mag = 0.0;
  double size = 0.0;
  if (signals_ && m <= 2) {
    const double c_prev = prev[dim_ - 1];
    for (Eigen::Index i = 0; i < n; ++i) {
      const double s = cur[i] + ((m == 1) ? ev0_[i] + ev1_[i] * c_prev : ev1_[i] * c_prev);
      cur[i] = hm * s;
      size = std::max(size, std::abs(cur[i]));
    }
    extra_mag = (m == 1) ? ev0_norm_ + ev1_norm_ * std::abs(c_prev) : ev1_norm_ * std::abs(c_prev);
  } else {
    x *= hm;
    size = x.cwiseAbs().maxCoeff();
  }
  extend_x_tail(m, extra_mag);
  y_m_.noalias() = Cw_ * x;
  double* Ym = Y_.data() + m;
  for (Eigen::Index w = 0; w < nw_; ++w) {
    double y = y_m_[w];
    if (signals_ && m == 1) y += w1_[watched_[static_cast<std::size_t>(w)]] * h_;
    Ym[w * (kMaxOrder + 1)] = y;
  }
  return size;
}

void TaylorFlow::extend_x_tail(int m, double extra_mag) {
  double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_;
  const double hm = h_ * kInv.v[m];
  if (signals_) cur[dim_ - 1] = (m == 1) ? h_ : 0.0;
  xmag_[static_cast<std::size_t>(m)] = hm * (normA_ * xmag_[static_cast<std::size_t>(m - 1)] + extra_mag);
}

void TaylorFlow::expand_outputs(const double* z, double h, bool /*continued: z is all it needs*/) {
  h_ = h;
  double norm = (max_step_ == std::numeric_limits<double>::infinity()) ? 0.0 : 1.0 / max_step_;
  theta_ = h * norm;
  double* k0 = K_.data();
  if (scaled_) {
    for (Eigen::Index i = 0; i < dim_; ++i) k0[i] = z[i] * isc_[static_cast<std::size_t>(i)];
  } else {
    std::copy(z, z + dim_, k0);
  }
  z = k0;  // from here on, the balanced coordinates
  xmag_[0] = inf_norm(z, n_);
  u_order_ = -1;
  const Eigen::Index nw = static_cast<Eigen::Index>(watched_.size());
  for (Eigen::Index w = 0; w < nw; ++w) {
    const int o = watched_[static_cast<std::size_t>(w)];
    double y = 0.0;
    for (Eigen::Index j = 0; j < n_; ++j) y += Cw_(w, j) * z[j];
    if (signals_) y += w0_[o] + w1_[o] * z[dim_ - 1];
    Y_(0, w) = y;
  }
  // Usually every watched output is clearly non-zero at the start, and its sign is that of
  // y(0): then the x block is expanded later, in one loop with the potentials, so that the
  // two recurrences' dependency chains overlap instead of running one after the other.
  bool decided = true;
  for (Eigen::Index w = 0; w < nw; ++w) {
    const double c = Y_(0, w);
    const std::size_t wi = static_cast<std::size_t>(w);
    // The cheap level first; where it cannot decide, the one from the terms actually summed.
    if (std::abs(c) > output_noise(static_cast<int>(w), 0) ||
        std::abs(c) > output_noise_exact(static_cast<int>(w), 0)) {
      sign_[wi] = c > 0 ? 1 : -1;
      zero_order_[wi] = 0;
    } else {
      sign_[wi] = 0;
      zero_order_[wi] = -1;
      decided = false;
    }
  }
  if (!decided) {
    // An output that vanishes at the start (a sign switch just handled) is almost always
    // decided by its slope: one order settles it, and the fused loop can still run (it
    // recomputes order 1 with the same operations). Otherwise, the full x expansion below.
    (this->*extend_)(1);
    decided = true;
    for (Eigen::Index w = 0; w < nw; ++w) {
      const std::size_t wi = static_cast<std::size_t>(w);
      if (zero_order_[wi] == 0) continue;
      const double c = Y_(1, w);
      if (std::abs(c) > output_noise(static_cast<int>(w), 1) ||
          std::abs(c) > output_noise_exact(static_cast<int>(w), 1)) {
        sign_[wi] = c > 0 ? 1 : -1;
        zero_order_[wi] = 1;
      } else {
        decided = false;
      }
    }
  }
  if (decided) {
    x_pending_ = true;
    order_x_ = 0;
    return;
  }
  x_pending_ = false;
  double peak = inf_norm(z, n_);
  const int min_order = signals_ ? 3 : 1;
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    const double size = (this->*extend_)(m);
    peak = std::max(peak, size);
    if (m >= min_order && size <= kNegligible * peak) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  for (Eigen::Index w = 0; w < nw; ++w) {
    std::int8_t s = 0;
    int k = -1;
    for (int q = 0; q <= order_x_; ++q) {
      const double c = Y_(q, w);
      if (std::abs(c) > output_noise_exact(static_cast<int>(w), q)) {
        s = c > 0 ? 1 : -1;
        k = q;
        break;
      }
    }
    sign_[static_cast<std::size_t>(w)] = s;
    zero_order_[static_cast<std::size_t>(w)] = k;
  }
}

void TaylorFlow::expand_potentials_impl(const std::int8_t* sign) {
  if (x_pending_ && expand_fast_ != nullptr) {
    (this->*expand_fast_)(sign);
  } else {
    (this->*expand_xi_)(sign);
  }
}

template <int N>
void TaylorFlow::expand_potentials_n(const std::int8_t* sign) {
  const Eigen::Index nxi = 2 * K_pairs_;
  double* k0 = K_.data();
  double peak = 0.0;
  for (Eigen::Index i = 0; i < nxi; ++i) peak = std::max(peak, std::abs(k0[n_ + i]));
  // Drive of each potential: +y for neuron 1 while y > 0, -y for neuron 2 while y < 0.
  double* dr = drive_.data();
  for (Eigen::Index i = 0; i < nxi; ++i) {
    const std::int8_t s = sign[src_[static_cast<std::size_t>(i)]];
    dr[i] = ((i % 2 == 0) ? (s > 0 ? 1.0 : 0.0) : (s < 0 ? -1.0 : 0.0)) * xinv_[static_cast<std::size_t>(i)];
  }
  const double* mu = mu_.data();
  const int* src = src_.data();
  const double* Y = Y_.data();
  // With the x block pending (see expand_outputs), it converges where expand_outputs would
  // have stopped it: the first order >= min_order negligible against its peak.
  bool x_done = !x_pending_;
  double peak_x = x_done ? 0.0 : xmag_[0];
  const int min_order = signals_ ? 3 : 1;
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    if (m > order_x_) {
      const double size_x = (N > 0) ? extend_x_n<N>(m) : extend_x_gemv(m);
      order_x_ = m;
      if (!x_done) {
        peak_x = std::max(peak_x, size_x);
        if (m >= min_order && size_x <= kNegligible * peak_x) x_done = true;
      }
    }
    const double hm = h_ * kInv.v[m];
    const double* prev = coeff(m - 1) + n_;
    double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_ + n_;
    double size = 0.0;
    for (Eigen::Index i = 0; i < nxi; ++i) {
      const double y = Y[src[i] * (kMaxOrder + 1) + (m - 1)];
      cur[i] = hm * (-mu[i] * prev[i] + dr[i] * y);
      size = std::max(size, std::abs(cur[i]));
    }
    peak = std::max(peak, size);
    if (x_done && m >= order_x_ && size <= kNegligible * peak) break;
  }
  x_pending_ = false;
  finish_expansion(m);
}

void TaylorFlow::finish_expansion(int m) {
  order_ = std::min(m, kMaxOrder);
  adequate_ = true;
  // Rigorous tail: ||K_{p+1} + K_{p+2} + ...|| <= ||K_p|| theta / (p + 1 - theta).
  // A sum, not a max, so that a NaN or inf anywhere in K_p reaches tail_ (see finite()).
  // Outputs see only x (and the signal clock, whose series is exact), and the x block's own
  // series obeys the same ratio bound, so their enclosure uses the x part of K_p alone: a tiny
  // output must not inherit the tail of large potentials next to it.
  const double* last = coeff(order_);
  double kx = 0.0;
  for (Eigen::Index i = 0; i < n_; ++i) kx += std::abs(last[i]);
  double kp = kx;  // the same sum continued over the rest of z
  for (Eigen::Index i = n_; i < dim_; ++i) kp += std::abs(last[i]);
  const double ratio = theta_ / (order_ + 1 - theta_);
  tail_ = kp * ratio;
  double x_tail = kx * ratio;
  if (order_ == kMaxOrder) {  // did not converge to negligible: keep the last term as slack
    tail_ += kp;
    x_tail += kx;
  }
  const Eigen::Index nw = static_cast<Eigen::Index>(watched_.size());
  for (Eigen::Index w = 0; w < nw; ++w)
    yrad_[static_cast<std::size_t>(w)] = row_norm_C_[static_cast<std::size_t>(w)] * x_tail;
  // Usually the whole state's tail is already negligible against the smallest threshold,
  // and it bounds every potential's tail: nothing more to do.
  xi_tail_uniform_ = tail_ <= kAdequate * min_delta_;
  if (xi_tail_uniform_) {
    adequate_ = outputs_adequate();
    return;
  }

  // Each potential's tail from its recurrence xi_{m+1} = h/(m+1) (-mu xi_m + d y_m): summed
  // over m > p, S <= h/(p+1) (mu (|xi_p| + S) + |y_p| + yrad), and h mu <= theta <= 1, so
  // S <= h/(p+1) (mu |xi_p| + |y_p| + yrad) / (1 - h mu/(p+1)).
  // 1 / (1 - x) <= 1 + 2 x for x = h mu / (p + 1) <= 1/2: no division per potential.
  const double hp = h_ / (order_ + 1);
  const double* Y = Y_.data();
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const std::size_t src = static_cast<std::size_t>(src_[qi]);
    const std::int8_t sg = drive_sign_[src];
    const bool driven = (q % 2 == 0) ? sg > 0 : sg < 0;
    const double kq = std::abs(last[n_ + q]);
    const double drive =
        driven ? (std::abs(Y[src * (kMaxOrder + 1) + static_cast<std::size_t>(order_)]) + yrad_[src]) * xinv_[qi]
               : 0.0;
    const double lm = hp * mu_[qi];
    double t = hp * (mu_[qi] * kq + drive) * (1.0 + 2.0 * lm);
    if (order_ == kMaxOrder) t += kq;
    xi_tail_[qi] = t;
    // Tails below 2^-50 of each event function's own scale: a quarter of the smallest touch
    // allowance (16 ulp of the threshold), and far below the resolution of a sign switch.
    if (driven && !(t <= kAdequate * delta_[qi])) adequate_ = false;
  }
  if (adequate_) adequate_ = outputs_adequate();
}

bool TaylorFlow::refine_further() {
  if (!finite()) return true;  // the caller stops on the overflow
  while (!adequate_) {
    if (order_ >= kMaxOrder) return false;
    // One more order with the general recurrences (the fast kernels compute the same bits
    // for the orders they cover, so the continued series is the same one).
    const int m = order_ + 1;
    (this->*extend_)(m);
    order_x_ = m;
    const double hm = h_ * kInv.v[m];
    const double* prev = coeff(m - 1) + n_;
    double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_ + n_;
    const double* Y = Y_.data();
    for (Eigen::Index i = 0; i < 2 * K_pairs_; ++i) {
      const std::size_t ii = static_cast<std::size_t>(i);
      const std::int8_t sg = drive_sign_[src_[ii]];
      const double dr = ((i % 2 == 0) ? (sg > 0 ? 1.0 : 0.0) : (sg < 0 ? -1.0 : 0.0)) * xinv_[ii];
      const double y = Y[static_cast<std::size_t>(src_[ii]) * (kMaxOrder + 1) + static_cast<std::size_t>(m - 1)];
      cur[i] = hm * (-mu_[ii] * prev[i] + dr * y);
    }
    finish_expansion(m);
  }
  return true;
}

void TaylorFlow::evaluate(double tau, double* z) const {
  if (evaluate_ != nullptr) {
    (this->*evaluate_)(tau, z);
  } else {
    const double* kp = coeff(order_);
    std::copy(kp, kp + dim_, z);
    for (int m = order_ - 1; m >= 0; --m) {
      const double* km = coeff(m);
      for (Eigen::Index i = 0; i < dim_; ++i) z[i] = z[i] * tau + km[i];
    }
  }
  if (scaled_)
    for (Eigen::Index i = 0; i < dim_; ++i) z[i] *= sc_[static_cast<std::size_t>(i)];
}

bool TaylorFlow::state_component(double tau, Eigen::Index i, double& x, double& dx) const {
  if (evaluate_ != nullptr) return false;  // the fused small-plant kernels: evaluate is cheap
  // Row i of the series by Horner, and its derivative in tau over h.
  double v = coeff(order_)[i], d = 0.0;
  for (int m = order_ - 1; m >= 0; --m) {
    d = d * tau + v;
    v = v * tau + coeff(m)[i];
  }
  const double s = scaled_ ? sc_[static_cast<std::size_t>(i)] : 1.0;
  x = v * s;
  dx = d * s / h_;
  return true;
}

bool TaylorFlow::component_bounds(double tau_hi, double* bound, double* curvature) const {
  // |p_i(tau)| <= sum_m |c_m| tau_hi^m on [0, tau_hi], |p_i''| <= sum_m m (m - 1) |c_m|
  // tau_hi^(m-2) (over h^2 in time); the margin covers Horner's rounding (at most 2 (order + 1)
  // ulps of that sum), in evaluate's fused kernels as in state_component.
  const double margin = 1.0 + 4.0 * (order_ + 2) * kEps;
  const double per_t2 = 1.0 / (h_ * h_);
  for (Eigen::Index i = 0; i < n_; ++i) {
    const double s = (scaled_ ? sc_[static_cast<std::size_t>(i)] : 1.0) * margin;
    double b = 0.0;
    for (int m = order_; m >= 0; --m) b = b * tau_hi + std::abs(coeff(m)[i]);
    bound[i] = b * s;
    if (curvature == nullptr) continue;
    double c = 0.0;
    for (int m = order_; m >= 2; --m) c = c * tau_hi + m * (m - 1.0) * std::abs(coeff(m)[i]);
    curvature[i] = c * s * per_t2;
  }
  return true;
}

}  // namespace neurospike
