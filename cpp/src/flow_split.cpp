// The shared part of the modal and the block flow (see flow_split.hpp).
#include "flow_split.hpp"

#include "flow_rules.hpp"

#include <algorithm>
#include <cmath>

namespace neurospike {

using namespace flow_rules;

void SplitFlow::init_split(std::size_t modes, std::size_t clusters) {
  const std::size_t P = static_cast<std::size_t>(2 * K_pairs_), nw = static_cast<std::size_t>(nw_);
  for (Eigen::Index k = 0; k < K_pairs_; ++k)
    for (int l = 0; l < 2; ++l) delta_.push_back(sys_->pairs[static_cast<std::size_t>(k)].delta[l]);
  drive_.assign(P, 0.0);
  pot_extra_.assign(P, 0.0);
  pot_fold_.assign(P, 0.0);
  out_fold_.assign(nw, 0.0);
  ytail_.assign(nw, 0.0);
  sig1_.assign(nw, 0.0);
  sig1mag_.assign(nw, 0.0);
  Ymag_.setZero(kMaxOrder + 1, nw_);
  exp_.assign(modes, 0);
  hom_.assign(modes, 0.0);
  reserve_terms(modes + clusters * kPolyTerms);
  poly_.assign(clusters, PolySlot{});
  const Eigen::Index width = static_cast<Eigen::Index>(clusters) * kPolyTerms;
  polyc_.setZero(nw_, width);
  polye_.setZero(static_cast<Eigen::Index>(P), width);
  forced_ = signals_ && !sys_->disturbance.empty();
}

void SplitFlow::start_sign(std::size_t wi, double full, double total, int count, double short_step) {
  if (std::abs(full) > kSignificance * total) {
    sign_[wi] = full > 0 ? 1 : -1;
    zero_order_[wi] = 0;
  } else {
    sign_[wi] = 0;
    zero_order_[wi] = -1;
    if (count > 0) shorter_ = std::min(shorter_, short_step);
  }
}

void SplitFlow::signs_from_series() {
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    if (zero_order_[wi] == 0) continue;
    for (int q = 1; q <= order_x_; ++q) {
      const double c = Y_(q, w);
      if (std::abs(c) > kSignificance * Ymag_(q, w)) {
        sign_[wi] = c > 0 ? 1 : -1;
        zero_order_[wi] = q;
        break;
      }
    }
  }
}

void SplitFlow::expand_potentials_impl(const std::int8_t* sign) {
  const std::size_t nm = lam_.size();
  const Eigen::Index P = 2 * K_pairs_;
  double* k0 = K_.data() + n_;
  double peak = 0.0;
  for (Eigen::Index q = 0; q < P; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const std::int8_t s = sign[src_[qi]];
    const double d = (q % 2 == 0) ? (s > 0 ? 1.0 : 0.0) : (s < 0 ? -1.0 : 0.0);
    drive_[qi] = d;
    int count = 0;
    double bound = 0.0, fold = 0.0, fast0 = 0.0;
    if (d != 0.0) {
      const double scale = delta_[qi] + std::abs(k0[q]);
      ExpTerm* terms = pot_terms_.data() + qi * term_stride_;
      for (std::size_t j = 0; j < nm; ++j) {
        if (!exp_[j]) continue;
        // xi's fast part Re(D e^{lambda t}); its threshold function delta - xi has -D.
        const std::complex<double> D = d * Gq_(q, static_cast<Eigen::Index>(j)) * hom_[j];
        fast0 += D.real();
        const double a = mag(D);
        if (a <= kFold * scale) {
          fold += a;
        } else {
          terms[count++] = term(-D, lam_[j], h_);
          bound += a;
        }
      }
      // A cluster's share e^{rho s} sum_j e_j s^j (rho = rate h), from the output's
      // polynomial c by (rho + mu_q h) e_j + (j + 1) e_{j + 1} = drive h c_j, from the top:
      // |rho| is far above mu_q h (a fast cluster), so the division is well conditioned.
      for (std::size_t i = 0; i < poly_.size(); ++i) {
        const PolySlot& ps = poly_[i];
        if (ps.deg < 0) continue;
        const double rho = ps.rate * h_;
        const double den = rho + mu_[qi] * h_;
        const Eigen::Index base = static_cast<Eigen::Index>(i) * kPolyTerms;
        double next = 0.0;
        for (int j = ps.deg; j >= 0; --j) {
          const double e = (d * h_ * polyc_(src_[qi], base + j) - (j + 1) * next) / den;
          polye_(q, base + j) = e;
          next = e;
        }
        fast0 += polye_(q, base);
        for (int j = 0; j <= ps.deg; ++j) {
          const double e = polye_(q, base + j), a = std::abs(e) * ps.peak[j];
          if (a <= kFold * scale) {
            fold += a;
          } else {
            terms[count++] = ExpTerm{rho, 0.0, -e, 0.0, j};
            bound += a;
          }
        }
      }
    }
    pot_count_[qi] = count;
    pot_bound_[qi] = bound;
    pot_fold_[qi] = fold + (d != 0.0 ? pot_extra_[qi] : 0.0);
    k0[q] -= fast0;  // the slow part's value at the start
    peak = std::max(peak, std::abs(k0[q]));
  }
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    if (m > order_x_) {
      series_order(m);
      order_x_ = m;
    }
    potentials_order(m);
    double size = 0.0;
    const double* cur = coeff(m) + n_;
    for (Eigen::Index q = 0; q < P; ++q) size = std::max(size, std::abs(cur[q]));
    peak = std::max(peak, size);
    if (m >= order_x_ && size <= kNegligible * peak) break;
  }
  finish(std::min(m, kMaxOrder));
}

void SplitFlow::potentials_order(int m) {
  const double hm = h_ * (1.0 / m);
  const double* prev = coeff(m - 1) + n_;
  double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_ + n_;
  const double* Y = Y_.data();
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const double y = Y[static_cast<std::size_t>(src_[qi]) * (kMaxOrder + 1) + static_cast<std::size_t>(m - 1)];
    cur[q] = hm * (-mu_[qi] * prev[q] + drive_[qi] * y);
  }
}

void SplitFlow::finish(int p) {
  order_ = p;
  adequate_ = true;
  double total = output_tails(p);
  // Each potential's tail from its recurrence, as in finish_expansion.
  const double hp = h_ / (p + 1);
  const double* last = coeff(p) + n_;
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const std::size_t src = static_cast<std::size_t>(src_[qi]);
    const bool driven = drive_[qi] != 0.0;
    const double drive = driven ? std::abs(Y_(p, static_cast<Eigen::Index>(src))) + ytail_[src] : 0.0;
    const double lm = hp * mu_[qi];
    const double t = hp * (mu_[qi] * std::abs(last[q]) + drive) * (1.0 + 2.0 * lm) + pot_fold_[qi];
    xi_tail_[qi] = t;
    total += t;
    if (driven && !(t <= kAdequate * delta_[qi])) adequate_ = false;
  }
  xi_tail_uniform_ = false;
  tail_ = total;  // NaN or inf anywhere reaches it (see finite())
  if (adequate_) adequate_ = outputs_adequate();
}

bool SplitFlow::refine_further() {
  if (!finite()) return true;  // the caller stops on the overflow
  while (!adequate_) {
    if (order_ >= kMaxOrder) return false;
    const int m = order_ + 1;
    if (m > order_x_) {
      series_order(m);
      order_x_ = m;
    }
    potentials_order(m);
    finish(m);
  }
  return true;
}

}  // namespace neurospike
