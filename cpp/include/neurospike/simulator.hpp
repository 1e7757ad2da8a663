// The hybrid arc, advanced event by event with exact (closed-form) flows and event times.
#pragma once

#include "neurospike/flow.hpp"
#include "neurospike/monitor.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <cstdint>
#include <functional>
#include <memory>
#include <limits>
#include <vector>

namespace neurospike {

// Why a simulation stopped. Running means it can be advanced further.
enum class Termination : int {
  Running = 0,
  TFinal = 1,       // t_final reached
  MaxJumps = 2,     // max_jumps jumps made
  StateBound = 3,   // max |x_i| exceeded state_bound
  NonFinite = 4,    // the state overflowed
  Interrupted = 5,  // the caller's interrupt check asked to stop
  Diverged = 6,     // the state provably outgrew what the kicks can pull back (DivergenceTest)
};

const char* to_string(Termination t);

struct Options {
  double t_final = 1.0;
  long long max_jumps = std::numeric_limits<long long>::max();
  double state_bound = std::numeric_limits<double>::infinity();
  bool record = true;  // keep spikes and flow segments (needed to sample the arc afterwards)
  FlowMethod flow = FlowMethod::Auto;  // see flow.hpp
  bool stop_diverged = true;  // stop with Diverged once DivergenceTest proves it
};

// The jump map (the paper's eq. (3)) on the augmented state z: neuron l (0 or 1) of pair k
// kicks x by -alpha_1 B[:, input] or +alpha_2 B[:, input] and its potential resets. Returns
// the kick's signed amplitude.
double apply_jump(const System& system, double* z, Eigen::Index k, int l);
// The kick's signed amplitude alone: -alpha_1 for neuron l = 0, +alpha_2 for l = 1.
inline double jump_kick(const NeuronPair& p, int l) { return (l == 0) ? -p.alpha[0] : p.alpha[1]; }

// Columnar logs, appended as the arc grows; the caller may take and clear them.
struct SpikeLog {
  std::vector<double> time;
  std::vector<int> pair;
  std::vector<int> neuron;  // 1 or 2
  std::vector<long long> jump;  // j after the jump (1 for the first spike)
  std::vector<double> z_before;  // augmented state just before, dim() values per spike
  std::size_t size() const { return time.size(); }
  void clear();
};

// Starts of flow segments: after every instant with jumps, every output sign switch and every
// signal breakpoint. Between consecutive starts the flow is one fixed linear flow, so the
// arc can be reconstructed exactly anywhere from them.
struct SegmentLog {
  FlowMethod method = FlowMethod::Taylor;  // the flow every segment of the run took
  std::vector<double> time;
  std::vector<double> z;         // dim() values per segment
  std::vector<std::int8_t> sign; // watched().size() values per segment
  std::size_t size() const { return time.size(); }
  void clear();
};

// Running summaries kept whatever `record` says, so that long runs need no event log.
struct Metrics {
  long long spikes = 0;
  double last_spike_time = std::numeric_limits<double>::quiet_NaN();
  double min_isi = std::numeric_limits<double>::infinity();  // over the whole run
  double min_isi_window = std::numeric_limits<double>::infinity();  // later spike >= window_start
  double max_abs_x_window = 0.0;  // sup |x_i| of the arc over t >= window_start (FlowMaxima)
  double max_abs_y_window = 0.0;
  double window_start = 0.0;
  double max_abs_x = 0.0;  // sup |x_i| of the arc over the whole run, by the same rule
};

class Simulator {
 public:
  // x0: (n,); xi0: (K, 2) initial potentials (>= 0). The system is validated and copied.
  Simulator(const System& system, const Eigen::VectorXd& x0, const Eigen::MatrixXd& xi0,
            const Options& options, double window_start = 0.0);
  // The flow keeps a pointer to the owned system.
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  // Advance the arc to min(t, t_final). `interrupted` is polled every few thousand steps; when
  // it returns true the run stops with Termination::Interrupted, keeping everything so far.
  Termination advance_to(double t, const std::function<bool()>& interrupted = {});

  // While a call's target falls inside a step (see advance_to), time() and the states are
  // those at the target; the step itself is taken by the next call.
  double time() const { return paused_ ? t_report_ : t_hi_; }
  long long jumps() const { return j_; }
  Termination termination() const { return term_; }
  const System& system() const { return sys_; }
  const Flow& flow() const { return *flow_; }
  // With flow=Auto: why the methods not taken were declined (None when forced).
  const Refusal& flow_declined() const { return declined_; }
  const Options& options() const { return opt_; }
  const Metrics& metrics() const { return metrics_; }
  // Augmented state z = [x; xi; c] (see flow.hpp).
  const Eigen::VectorXd& augmented_state() const { return paused_ ? z_report_ : z_; }
  Eigen::VectorXd state() const { return augmented_state().head(sys_.nstates()); }
  Eigen::MatrixXd potentials() const;  // (K, 2)
  long long steps() const { return steps_; }

  SpikeLog& spikes() { return spikes_; }
  SegmentLog& segments() { return segments_; }

 private:
  System sys_;
  Refusal declined_;
  std::unique_ptr<Flow> flow_;
  Options opt_;
  // The flow continues from the state its last advance() produced (see Flow::expand_outputs):
  // true from the first committed step on, since between steps z changes only by jumps (through
  // the flow), the potentials' resets and the signal clock, none of them the plant's state.
  bool flow_continued_ = false;
  DivergenceTest divergence_;
  FlowMaxima flow_maxima_;
  Eigen::VectorXd z_, z_next_, z_window_;
  Eigen::VectorXd z_report_;  // the state at the last target, when it fell inside a step
  bool paused_ = false;
  double t_report_ = 0.0;
  double t_hi_ = 0.0, t_lo_ = 0.0;  // time as an unevaluated double-double sum
  long long j_ = 0;
  long long steps_ = 0;
  Termination term_ = Termination::Running;
  std::vector<std::int8_t> pattern_;
  bool segment_due_ = true;
  double next_break_ = std::numeric_limits<double>::infinity();
  double h_hint_ = std::numeric_limits<double>::infinity();
  std::vector<char> must_fire_;
  std::vector<double> cand_;  // per potential: zero found in this step (tau), or infinity
  std::vector<double> y_;     // all outputs, for the window metrics
  // Threshold search workspace: per potential, delta - xi(tau) as a polynomial; the potentials
  // to search this step, in the order they are searched.
  struct Candidate {
    std::size_t fi;
    double rest, guess;
    Enclosure enc;
    const ExpTerm* terms;  // the fast modes' part of the function (modal path), nterms of them
    int nterms;
    double terms_bound;
  };
  std::vector<ExpTerm> neg_terms_;  // an output's terms with its sign applied
  std::vector<double> poly_;
  std::vector<Candidate> cands_;
  int ncand_ = 0;  // candidates of the last threshold search
  SpikeLog spikes_;
  SegmentLog segments_;
  Metrics metrics_;

  // One step of the arc, in the order advance takes them.
  struct Step {
    double h = 0.0;
    bool to_final = false;  // ends exactly at t_final
    bool to_break = false;  // ends exactly at the next signal breakpoint
    bool short_step = false;  // shortened for a zero at the start (Flow::shorter_step)
  };
  Termination advance(double t, const std::function<bool()>& interrupted);
  Step choose_step() const;
  void expand_step(Step& st);  // expansion (shortening the step if needed), segment log
  bool search_events(double h, double& tau);  // true if an event is at tau in (0, 1]
  bool search_thresholds(double h, double& best);
  bool search_switches(double& best);
  double simultaneity(double h, double tau) const;
  bool commit_step(const Step& st, bool event, double tau);  // false if the run stops
  void flush_segment();
  bool fire_ready();  // fire every neuron at/above threshold now; false if max_jumps hit
  void advance_time(double dt);
  void update_next_break();
  bool check_state();  // false (and termination set) if bound exceeded or not finite
  void note_state_for_metrics();
  void note_flow_maxima(double t0, double h, double tau_end);  // inside a step: the maxima of |x|
};

}  // namespace neurospike
