#include "neurospike/simulator.hpp"

#include "neurospike/roots.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace neurospike {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr long long kInterruptEvery = 4096;

// The steps of advance() are separate functions for reading, but one loop for the compiler:
// called once per step, a call each costs about 3% on the small benchmark plants.
#if defined(__GNUC__)
#define NS_INLINE [[gnu::always_inline]] inline
#else
#define NS_INLINE inline
#endif

// True when c0 + c1 s + ... (c_m for m >= 2 summing to `rest` in magnitude) is provably above
// the enclosure r on [0, T], T <= 1: first_nonpositive's first test, here on sums the caller
// forms anyway while gathering the coefficients. Most searches of a step end with this
// test, and the call would cost more than the test itself.
inline bool clearly_positive(double c0, double c1, double rest, double T, double r) {
  const double T2 = T * T;  // sum_{m>=2} |c_m| T^m <= T^2 rest for T <= 1
  const double lower = c0 + std::min(0.0, c1 * T) - T2 * rest;
  const double mag = std::abs(c0) + std::abs(c1) * T + T2 * rest;
  return lower > r + 8.0 * kEps * mag;
}

// The enclosure of Enclosure e on [0, T], T <= 1, for a polynomial whose coefficients of
// order >= 2 sum to `rest` in magnitude: its bound at T.
inline double radius_at(const Enclosure& e, double c1, double rest, double T) {
  return e.fixed + e.rel * (e.q0 + std::abs(c1) * T + T * T * rest);
}

}  // namespace

const char* to_string(Termination t) {
  switch (t) {
    case Termination::Running: return "running";
    case Termination::TFinal: return "t_final";
    case Termination::MaxJumps: return "max_jumps";
    case Termination::StateBound: return "state_bound";
    case Termination::NonFinite: return "non_finite";
    case Termination::Interrupted: return "interrupted";
    case Termination::Diverged: return "diverged";
  }
  return "unknown";
}

void SpikeLog::clear() {
  time.clear();
  pair.clear();
  neuron.clear();
  jump.clear();
  z_before.clear();
}

void SegmentLog::clear() {
  time.clear();
  z.clear();
  sign.clear();
}

Simulator::Simulator(const System& system, const Eigen::VectorXd& x0, const Eigen::MatrixXd& xi0,
                     const Options& options, double window_start)
    : sys_(system), flow_(make_flow((sys_.validate(), sys_), options.flow, &declined_)), opt_(options),
      divergence_(sys_), flow_maxima_(sys_) {
  const Eigen::Index n = sys_.nstates();
  const Eigen::Index K = sys_.npairs();
  if (x0.size() != n) {
    std::ostringstream s;
    s << "initial_state must have " << n << " entries, got " << x0.size();
    throw std::invalid_argument(s.str());
  }
  if (xi0.rows() != K || xi0.cols() != 2) {
    std::ostringstream s;
    s << "initial_potentials must have shape (" << K << ", 2), got (" << xi0.rows() << ", "
      << xi0.cols() << ")";
    throw std::invalid_argument(s.str());
  }
  for (Eigen::Index i = 0; i < n; ++i)
    if (!std::isfinite(x0[i]))
      throw std::invalid_argument("initial_state[" + std::to_string(i) + "] is not finite");
  for (Eigen::Index k = 0; k < K; ++k)
    for (int l = 0; l < 2; ++l)
      if (!std::isfinite(xi0(k, l)) || xi0(k, l) < 0)
        throw std::invalid_argument("initial_potentials[" + std::to_string(k) + ", " +
                                    std::to_string(l) + "] must be finite and >= 0, got " +
                                    std::to_string(xi0(k, l)));
  if (!(std::isfinite(opt_.t_final) && opt_.t_final > 0))
    throw std::invalid_argument("t_final must be finite and > 0, got " +
                                std::to_string(opt_.t_final));
  if (opt_.max_jumps < 0)
    throw std::invalid_argument("max_jumps must be >= 0, got " + std::to_string(opt_.max_jumps));
  if (!(opt_.state_bound > 0))
    throw std::invalid_argument("state_bound must be > 0, got " + std::to_string(opt_.state_bound));
  if (!std::isfinite(window_start))
    throw std::invalid_argument("window_start must be finite");

  z_.setZero(flow_->dim());
  z_.head(n) = x0;
  for (Eigen::Index k = 0; k < K; ++k) {
    z_[n + 2 * k] = xi0(k, 0);
    z_[n + 2 * k + 1] = xi0(k, 1);
  }
  z_next_ = z_;
  z_report_ = z_;
  z_window_ = z_;
  pattern_.assign(flow_->watched().size(), 0);
  must_fire_.assign(static_cast<std::size_t>(2 * K), 0);
  cand_.assign(static_cast<std::size_t>(2 * K), std::numeric_limits<double>::infinity());
  y_.assign(static_cast<std::size_t>(sys_.C.rows()), 0.0);
  poly_.assign(static_cast<std::size_t>(2 * K * (kMaxOrder + 1)), 0.0);
  cands_.resize(static_cast<std::size_t>(2 * K));
  metrics_.window_start = window_start;
  if (opt_.record) {
    // Room for a typical short run up front: growing eight logs from empty by doubling costs
    // about as much as recording itself on a run of a few hundred spikes.
    const std::size_t r = 256, d = static_cast<std::size_t>(flow_->dim());
    spikes_.time.reserve(r);
    spikes_.pair.reserve(r);
    spikes_.neuron.reserve(r);
    spikes_.jump.reserve(r);
    spikes_.z_before.reserve(r * d);
    segments_.time.reserve(r);
    segments_.z.reserve(r * d);
    segments_.sign.reserve(r * flow_->watched().size());
  }
  flow_->set_piece(0.0);
  update_next_break();
  // Steps are at most 1 / ||M||_inf long; refuse horizons that would need more steps than
  // could ever run (a leak or gain of 1e300, say) instead of appearing to hang. The limit is
  // years of steps, so that a far horizon bounded by max_jumps ("run 1e6 spikes") still runs.
  const double steps_needed = opt_.t_final / flow_->max_step();
  if (steps_needed > 1e15) {
    std::ostringstream s;
    s << "the closed loop's rate ||M||_inf = " << 1.0 / flow_->max_step() << " needs about "
      << steps_needed << " steps to reach t_final = " << opt_.t_final
      << " (more than 1e15): rescale time or the plant/neuron parameters";
    throw std::invalid_argument(s.str());
  }
  segments_.method = flow_->method();
  note_state_for_metrics();
  check_state();  // an initial state beyond state_bound stops the run at t = 0
}

Eigen::MatrixXd Simulator::potentials() const {
  const Eigen::Index n = sys_.nstates();
  Eigen::MatrixXd xi(sys_.npairs(), 2);
  for (Eigen::Index k = 0; k < sys_.npairs(); ++k) {
    xi(k, 0) = augmented_state()[n + 2 * k];
    xi(k, 1) = augmented_state()[n + 2 * k + 1];
  }
  return xi;
}

void Simulator::update_next_break() {
  next_break_ = std::numeric_limits<double>::infinity();
  for (const PiecewiseLinear* sig : {&sys_.disturbance, &sys_.noise}) {
    if (sig->empty()) continue;
    const Eigen::Index k = sig->piece(t_hi_) + 1;
    if (k < sig->times.size()) next_break_ = std::min(next_break_, sig->times[k]);
  }
}

void Simulator::advance_time(double dt) {
  // Two-sum keeps the rounding error of every addition, so times after millions of events
  // are still correctly rounded.
  const double s = t_hi_ + dt;
  const double bb = s - t_hi_;
  const double err = (t_hi_ - (s - bb)) + (dt - bb);
  const double lo = t_lo_ + err;
  t_hi_ = s + lo;
  t_lo_ = lo - (t_hi_ - s);
}

void Simulator::note_state_for_metrics() {
  const Eigen::Index n = sys_.nstates();
  for (Eigen::Index i = 0; i < n; ++i) metrics_.max_abs_x = std::max(metrics_.max_abs_x, std::abs(z_[i]));
  if (t_hi_ < metrics_.window_start) return;
  for (Eigen::Index i = 0; i < n; ++i)
    metrics_.max_abs_x_window = std::max(metrics_.max_abs_x_window, std::abs(z_[i]));
  flow_->outputs(z_.data(), y_.data());
  for (double y : y_) metrics_.max_abs_y_window = std::max(metrics_.max_abs_y_window, std::abs(y));
}

bool Simulator::check_state() {
  const Eigen::Index n = sys_.nstates();
  for (Eigen::Index i = 0; i < z_.size(); ++i)
    if (!std::isfinite(z_[i])) {
      term_ = Termination::NonFinite;
      return false;
    }
  for (Eigen::Index i = 0; i < n; ++i)
    if (std::abs(z_[i]) > opt_.state_bound) {
      term_ = Termination::StateBound;
      return false;
    }
  return true;
}

bool Simulator::fire_ready() {
  const Eigen::Index n = sys_.nstates();
  const Eigen::Index K = sys_.npairs();
  const Eigen::Index dim = flow_->dim();
  bool fired = false;
  for (Eigen::Index k = 0; k < K; ++k) {
    const NeuronPair& p = sys_.pairs[static_cast<std::size_t>(k)];
    for (int l = 0; l < 2; ++l) {
      const Eigen::Index i = n + 2 * k + l;
      const std::size_t fi = static_cast<std::size_t>(2 * k + l);
      if (!(must_fire_[fi] || z_[i] >= p.delta[l])) continue;
      if (j_ >= opt_.max_jumps) {
        // Stopped inside an instant: the jumps made so far still start a segment, so that
        // sampling at the end time gives the state after them.
        term_ = Termination::MaxJumps;
        if (fired) segment_due_ = true;
        return false;
      }
      must_fire_[fi] = 0;
      const double t = t_hi_;
      if (opt_.record) {
        spikes_.time.push_back(t);
        spikes_.pair.push_back(static_cast<int>(k));
        spikes_.neuron.push_back(l + 1);
        spikes_.jump.push_back(j_ + 1);
        spikes_.z_before.insert(spikes_.z_before.end(), z_.data(), z_.data() + dim);
      }
      // Eq. (JumpMap) as apply_jump states it; the flow applies the kick so that a method
      // carrying its own coordinates of the state moves them too.
      flow_->jump(z_.data(), p.input, jump_kick(p, l));
      z_[i] = 0.0;
      ++j_;
      ++metrics_.spikes;
      if (!std::isnan(metrics_.last_spike_time)) {
        const double isi = t - metrics_.last_spike_time;
        metrics_.min_isi = std::min(metrics_.min_isi, isi);
        if (t >= metrics_.window_start)
          metrics_.min_isi_window = std::min(metrics_.min_isi_window, isi);
      }
      metrics_.last_spike_time = t;
      fired = true;
      note_state_for_metrics();
      if (!check_state()) {
        segment_due_ = true;
        return false;
      }
    }
  }
  if (fired) segment_due_ = true;
  return true;
}

double apply_jump(const System& sys, double* z, Eigen::Index k, int l) {
  // Eq. (JumpMap): neuron 1 kicks by -B alpha_1, neuron 2 by +B alpha_2; only the firing
  // potential resets.
  const NeuronPair& p = sys.pairs[static_cast<std::size_t>(k)];
  const double kick = jump_kick(p, l);
  const Eigen::Index n = sys.nstates();
  for (Eigen::Index r = 0; r < n; ++r) z[r] += kick * sys.B(r, p.input);
  z[n + 2 * k + l] = 0.0;
  return kick;
}

void Simulator::note_flow_maxima(double t0, double h, double tau_end) {
  // The arc between the step's ends, split at the window's start when it falls inside the step,
  // and the turning points of each state on each part (FlowMaxima). z_next_ holds the step's
  // start here. What is known already (the maximum so far and the part's ends, which the
  // metrics take anyway) spares the search of the states that cannot exceed it.
  const Eigen::Index n = sys_.nstates();
  auto part = [&](double tau_lo, const double* x_lo, double tau_hi, const double* x_hi, double& maximum) {
    double known = maximum;
    for (Eigen::Index i = 0; i < n; ++i) known = std::max({known, std::abs(x_lo[i]), std::abs(x_hi[i])});
    maximum = std::max(known, flow_maxima_.interior(*flow_, t0, h, tau_lo, x_lo, tau_hi, x_hi, known));
  };
  if (t_hi_ <= metrics_.window_start) {  // before the window: the whole run's maximum only
    part(0.0, z_next_.data(), tau_end, z_.data(), metrics_.max_abs_x);
    return;
  }
  double tau_lo = 0.0;
  const double* x_lo = z_next_.data();
  if (t0 < metrics_.window_start) {
    tau_lo = (metrics_.window_start - t0) / h;
    flow_->evaluate(tau_lo, z_window_.data());
    x_lo = z_window_.data();
    part(0.0, z_next_.data(), tau_lo, x_lo, metrics_.max_abs_x);
  }
  // In the window both maxima take the same turning points; the window's, the smaller, prunes.
  part(tau_lo, x_lo, tau_end, z_.data(), metrics_.max_abs_x_window);
  metrics_.max_abs_x = std::max(metrics_.max_abs_x, metrics_.max_abs_x_window);
}

void Simulator::flush_segment() {
  // After the last jumps of a call, so that sampling at the end time gives the post-jump state.
  if (segment_due_ && opt_.record) {
    segments_.time.push_back(t_hi_);
    segments_.z.insert(segments_.z.end(), z_.data(), z_.data() + z_.size());
    segments_.sign.insert(segments_.sign.end(), pattern_.begin(), pattern_.end());
  }
  segment_due_ = false;
}

Termination Simulator::advance_to(double t_target, const std::function<bool()>& interrupted) {
  const Termination t = advance(t_target, interrupted);
  flush_segment();
  return t;
}

NS_INLINE Simulator::Step Simulator::choose_step() const {
  // Steps no longer than the flow's rigorous limit; after an event, about four times the
  // time to it, so that fast spiking uses short, low-order expansions instead of long steps
  // cut short at the first event, but at least half the last step: with several pairs the
  // next event (another pair's) is often as far away as before, and steps that stop short
  // of it are wasted (4-state MIMO benchmark: 1020 -> 846 steps for 686 spikes).
  // Only t_final and the signal breakpoints cut a step, never the caller's target, so that
  // the steps (and so every rounding) do not depend on how the run is cut into calls.
  Step st;
  const double to_end = (opt_.t_final - t_hi_) - t_lo_;
  st.h = std::min({flow_->max_step(), h_hint_, to_end});
  if (sys_.has_signals() && next_break_ < std::numeric_limits<double>::infinity()) {
    const double to_bp = (next_break_ - t_hi_) - t_lo_;
    if (to_bp <= st.h) {
      st.h = to_bp;
      st.to_break = true;
    }
  }
  st.to_final = !st.to_break && st.h == to_end;
  return st;
}

NS_INLINE void Simulator::expand_step(Step& st) {
  // Expand the flow; where a tail would not be negligible against the event function it
  // encloses (magnitudes far apart), halve the step: the tails shrink like h^(p+1).
  for (int halvings = 0;; ++halvings) {
    flow_->expand_outputs(z_.data(), st.h, flow_continued_);
    if (flow_->shorter_step() < st.h) {
      st.h = flow_->shorter_step();
      st.short_step = true;
      st.to_break = st.to_final = false;
      flow_->expand_outputs(z_.data(), st.h, flow_continued_);
    }
    flow_->expand_potentials(flow_->signs());
    if (flow_->refine() || halvings == 60) break;
    st.h *= 0.5;
    st.to_break = st.to_final = false;
  }
  const int nw = static_cast<int>(flow_->watched().size());
  const std::int8_t* sign = flow_->signs();
  for (int w = 0; w < nw; ++w)
    if (sign[w] != pattern_[static_cast<std::size_t>(w)]) {
      segment_due_ = true;
      pattern_[static_cast<std::size_t>(w)] = sign[w];
    }
  if (segment_due_ && opt_.record) {
    const Eigen::Index dim = flow_->dim();
    segments_.time.push_back(t_hi_);
    segments_.z.insert(segments_.z.end(), z_.data(), z_.data() + dim);
    segments_.sign.insert(segments_.sign.end(), pattern_.begin(), pattern_.end());
  }
  segment_due_ = false;
}

NS_INLINE bool Simulator::search_events(double h, double& best) {
  // Event search over tau in (0, 1]: thresholds of the integrating potentials, then sign
  // switches of the watched outputs. `best` only shrinks, so every search is bounded by
  // the earliest event found so far (plus the simultaneity tolerance for thresholds).
  best = 1.0;
  const bool thresholds = search_thresholds(h, best);
  const bool switches = search_switches(best);
  return thresholds || switches;
}

NS_INLINE bool Simulator::search_thresholds(double h, double& best) {
  const Eigen::Index n = sys_.nstates();
  const Eigen::Index K = sys_.npairs();
  const int p = flow_->order();
  bool event = false;
  // Threshold searches in two passes. First, every integrating potential's polynomial
  // delta - xi(tau) is gathered, and those clearly above zero on the whole step are set
  // aside; the rest are then searched earliest-looking first (by the secant through tau = 0
  // and 1), so that the first zero polished bounds the later searches, which then mostly
  // end at the cheap test instead of polishing a zero that is not the step's event.
  int ncand = 0;
  const std::size_t stride = static_cast<std::size_t>(kMaxOrder + 1);
  for (Eigen::Index k = 0; k < K; ++k) {
    const NeuronPair& pr = sys_.pairs[static_cast<std::size_t>(k)];
    const std::int8_t s = pattern_[static_cast<std::size_t>(flow_->watched_index(k))];
    for (int l = 0; l < 2; ++l) {
      const std::size_t fi = static_cast<std::size_t>(2 * k + l);
      cand_[fi] = std::numeric_limits<double>::infinity();  // no zero on this step
      if (!((l == 0 && s > 0) || (l == 1 && s < 0))) continue;  // leaking only: cannot rise
      const Eigen::Index i = n + 2 * k + l;
      double* c = poly_.data() + fi * stride;
      // In the caller's units: the flow's coefficients times a power of two (exact), or as
      // they are for the unscaled plants that are most of the runs.
      const double sc = flow_->scale(i);
      const double xi0 = sc * flow_->coeff(0)[i];
      c[0] = pr.delta[l] - xi0;
      c[1] = -sc * flow_->coeff(1)[i];
      double rest = 0.0, sum = 0.0;
      if (flow_->scaled()) {
        for (int m = 2; m <= p; ++m) {
          c[m] = -sc * flow_->coeff(m)[i];
          rest += std::abs(c[m]);
          sum += c[m];
        }
      } else {
        for (int m = 2; m <= p; ++m) {
          c[m] = -flow_->coeff(m)[i];
          rest += std::abs(c[m]);
          sum += c[m];
        }
      }
      // The rule is that a potential reaching its threshold within rounding fires. The
      // computed potential carries rounding of the magnitudes summed to form it; at a
      // tangential touch those cancel, so the search's own allowance (relative to the
      // shifted coefficients, which vanish there) would leave the outcome to the last ulp.
      // Those magnitudes are taken where the potential is evaluated (delta, |xi(0)| and
      // sum |c_m| tau^m), not over the whole step: a potential far from its threshold's
      // scale at tau = 1 (a tiny threshold, a large drive) is still decided at its own scale.
      const Enclosure enc{flow_->potential_tail(2 * k + l), 16.0 * kEps,
                          pr.delta[l] + std::abs(xi0)};
      // On the modal path, the fast modes' exponentials too; their amplitudes bound them.
      int nterms = 0;
      double tb = 0.0;
      const ExpTerm* terms = flow_->potential_terms(2 * k + l, nterms, tb);
      if (clearly_positive(c[0], c[1], rest, 1.0, radius_at(enc, c[1], rest, 1.0) + tb)) continue;
      const double end = c[0] + c[1] + sum;  // about p(1)
      Candidate& cd = cands_[static_cast<std::size_t>(ncand++)];
      cd.fi = fi;
      cd.rest = rest;
      cd.enc = enc;
      cd.terms = terms;
      cd.nterms = nterms;
      cd.terms_bound = tb;
      cd.guess = end < 0.0 ? c[0] / (c[0] - end) : 2.0;
    }
  }
  ncand_ = ncand;
  // Insertion sort: a handful of candidates at most.
  for (std::size_t a = 1; a < static_cast<std::size_t>(ncand); ++a)
    for (std::size_t b = a; b > 0 && cands_[b].guess < cands_[b - 1].guess; --b)
      std::swap(cands_[b], cands_[b - 1]);
  for (int a = 0; a < ncand; ++a) {
    const Candidate& cd = cands_[static_cast<std::size_t>(a)];
    const double* c = poly_.data() + cd.fi * stride;
    const double T = std::min(1.0, best + simultaneity(h, best));
    if (T < 1.0 && clearly_positive(c[0], c[1], cd.rest, T, radius_at(cd.enc, c[1], cd.rest, T) + cd.terms_bound))
      continue;
    double root;
    if (cd.nterms > 0 ? first_nonpositive(c, p, cd.enc, cd.terms, cd.nterms, T, root)
                      : first_nonpositive(c, p, cd.enc, T, root)) {
      cand_[cd.fi] = root;
      if (root < best) best = root;
      event = true;
    }
  }
  return event;
}

NS_INLINE bool Simulator::search_switches(double& best) {
  const int nw = static_cast<int>(flow_->watched().size());
  const int p = flow_->order();
  double coeffs[kMaxOrder + 1];
  bool event = false;
  for (int w = 0; w < nw; ++w) {
    const std::int8_t s = pattern_[static_cast<std::size_t>(w)];
    if (s == 0) continue;  // output vanishes identically on this step
    const int k0 = flow_->zero_order(w);
    const double* y = flow_->output_coeff(w);
    const int deg = p - k0;
    if (deg < 1) continue;  // a non-zero constant: no switch
    // Divide out the zero of order k0 at the start (a switch or a touch just handled).
    const double* poly = y + k0;
    double rest = 0.0;
    for (int m = 2; m <= deg; ++m) rest += std::abs(poly[m]);
    // The fast modes' exponentials (modal path): only with the zero order 0, since the flow
    // shortens a step that starts at a zero while they move the output.
    int nterms = 0;
    double tb = 0.0;
    const ExpTerm* terms = flow_->output_terms(w, nterms, tb);
    if (nterms > 0 && k0 != 0) throw std::logic_error("fast modes at an output's zero (please report this plant)");
    if (clearly_positive(s * poly[0], s * poly[1], rest, best, flow_->output_radius(w) + tb)) continue;
    if (s < 0) {
      for (int m = 0; m <= deg; ++m) coeffs[m] = -poly[m];
      poly = coeffs;
      neg_terms_.assign(terms, terms + nterms);
      for (ExpTerm& t : neg_terms_) {
        t.a = -t.a;
        t.b = -t.b;
      }
      terms = neg_terms_.data();
    }
    double root;
    const bool found = nterms > 0 ? first_nonpositive(poly, deg, Enclosure{flow_->output_radius(w), 0.0, 0.0}, terms,
                                                      nterms, best, root)
                                  : first_nonpositive(poly, deg, flow_->output_radius(w), best, root);
    if (found && root < best) {
      best = root;
      event = true;
    }
  }
  return event;
}

NS_INLINE double Simulator::simultaneity(double h, double tau) const {
  // Zeros this close (in step units, plus two ulps of t) are one instant: their times could
  // not be told apart once rounded, so they fire together in pair order.
  return 8.0 * kEps * std::max(tau, 1e-3) + 2.0 * kEps * std::abs(t_hi_) / h;
}

NS_INLINE bool Simulator::commit_step(const Step& st, bool event, double tau) {
  const Eigen::Index n = sys_.nstates();
  const Eigen::Index dim = flow_->dim();
  flow_->advance(event ? tau : 1.0, z_next_.data());
  flow_continued_ = true;
  for (Eigen::Index i = 0; i < dim; ++i)
    if (!std::isfinite(z_next_[i])) {
      term_ = Termination::NonFinite;
      return false;
    }
  z_.swap(z_next_);
  const double h = st.h;
  const double t0 = t_hi_;
  const double tol = simultaneity(h, tau);  // at the step's start time, as the search used
  if (!event && st.to_final) {
    t_hi_ = opt_.t_final;
    t_lo_ = 0.0;
  } else if (!event && st.to_break) {
    t_hi_ = next_break_;
    t_lo_ = 0.0;
  } else {
    advance_time(h * tau);
  }
  // A step shortened for a zero at its start says nothing of the steps the flow allows next.
  // Without a slow rate (every mode fast, no leak) the flow allows any step: the floor is then
  // none, or every step would run to t_final past events 1e-4 s apart, its search carrying
  // every mode as an exponential (the motor of tools/plants.py: 6x the Taylor path's time).
  if (!(st.short_step && !event)) {
    const double floor = std::isfinite(flow_->max_step()) ? 1e-3 * flow_->max_step() : 0.0;
    h_hint_ = event ? std::max({4.0 * h * tau, 0.5 * h, floor}) : 2.0 * h;
  }
  if (event) {
    for (std::size_t fi = 0; fi < cand_.size(); ++fi)
      if (cand_[fi] <= tau + tol) must_fire_[fi] = 1;
    // A potential within its rounding allowance of the threshold at this instant touches it
    // and fires now, with the others of the instant in pair order: its own search, bounded by
    // the earliest event, may place that touch a few ulps later (where the allowance band is
    // wide, as where the modal path forms xi from large fast and slow parts), and it would
    // then fire at the same time in a later instant, out of order.
    for (int a = 0; a < ncand_; ++a) {
      const Candidate& cd = cands_[static_cast<std::size_t>(a)];
      if (must_fire_[cd.fi]) continue;
      const NeuronPair& pr = sys_.pairs[cd.fi / 2];
      const int l = static_cast<int>(cd.fi % 2);
      const double* c = poly_.data() + cd.fi * static_cast<std::size_t>(kMaxOrder + 1);
      const double gap = pr.delta[l] - z_[n + static_cast<Eigen::Index>(cd.fi)];
      if (gap <= radius_at(cd.enc, c[1], cd.rest, tau) + 64.0 * kEps * cd.terms_bound) must_fire_[cd.fi] = 1;
    }
  }
  note_flow_maxima(t0, h, event ? tau : 1.0);
  note_state_for_metrics();
  // z is finite (checked above); only the bound remains.
  for (Eigen::Index i = 0; i < n; ++i)
    if (std::abs(z_[i]) > opt_.state_bound) {
      term_ = Termination::StateBound;
      return false;
    }
  return true;
}

Termination Simulator::advance(double t_target, const std::function<bool()>& interrupted) {
  if (term_ != Termination::Running && term_ != Termination::Interrupted) return term_;
  term_ = Termination::Running;
  if (std::isnan(t_target)) throw std::invalid_argument("advance_to: t is NaN");
  t_target = std::min(t_target, opt_.t_final);
  paused_ = false;
  long long stalled = 0;

  while (true) {
    if (!fire_ready()) return term_;
    if (opt_.stop_diverged && divergence_.applies() && divergence_.proves(z_.data())) {
      term_ = Termination::Diverged;
      return term_;
    }
    const double remaining = (t_target - t_hi_) - t_lo_;
    if (remaining <= 0.0) {
      if (t_target >= opt_.t_final) term_ = Termination::TFinal;
      return term_;
    }
    if (interrupted && (steps_ % kInterruptEvery) == 0 && steps_ > 0 && interrupted()) {
      term_ = Termination::Interrupted;
      return term_;
    }
    ++steps_;
    if (sys_.has_signals() && t_hi_ >= next_break_) {
      flow_->set_piece(t_hi_);
      z_[flow_->dim() - 1] = 0.0;
      update_next_break();
      segment_due_ = true;
    }
    Step st = choose_step();
    expand_step(st);
    if (!flow_->finite()) {
      term_ = Termination::NonFinite;
      return term_;
    }
    double tau = 1.0;
    const bool event = search_events(st.h, tau);
    // A target inside this step (a chunk boundary) does not cut it: the state there is read
    // off the expansion and the step is taken again, identically, by the next call.
    if ((event ? st.h * tau : st.h) > remaining) {
      flow_->evaluate(remaining / st.h, z_report_.data());
      paused_ = true;
      t_report_ = t_target;
      --steps_;
      return term_;
    }
    if (!commit_step(st, event, tau)) return term_;
    if (event) {
      stalled = (tau == 0.0) ? stalled + 1 : 0;
      if (stalled > 1000)
        throw std::runtime_error("event search made no progress at t = " +
                                 std::to_string(t_hi_) + " (please report this plant)");
    }
  }
}

}  // namespace neurospike
