// One-off set-up cost of the block decomposition against LAPACK's dgeev with right
// eigenvectors (what numpy.linalg.eig calls) and today's modal basis, side by side in one
// run: medians over repeats, random plants A = R / sqrt(n) - 1.2 I (tools/plants.py's
// random_stable). Usage: bench_blocks [n ...]
#include "neurospike/blocks.hpp"
#include "neurospike/modal.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

extern "C" void dgeev_(const char*, const char*, const int*, double*, const int*, double*, double*, double*,
                       const int*, double*, const int*, double*, const int*, int*, std::size_t, std::size_t);

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

template <class F>
double time_once(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void eig(const Eigen::MatrixXd& A) {
  const int n = static_cast<int>(A.rows()), one = 1;
  Eigen::MatrixXd a = A, vr(n, n);
  std::vector<double> wr(static_cast<std::size_t>(n)), wi(static_cast<std::size_t>(n));
  int info = 0, lwork = -1;
  double q = 0.0, vl = 0.0;
  dgeev_("N", "V", &n, a.data(), &n, wr.data(), wi.data(), &vl, &one, vr.data(), &n, &q, &lwork, &info, 1, 1);
  lwork = static_cast<int>(q);
  std::vector<double> work(static_cast<std::size_t>(lwork));
  dgeev_("N", "V", &n, a.data(), &n, wr.data(), wi.data(), &vl, &one, vr.data(), &n, work.data(), &lwork, &info, 1,
         1);
  if (info != 0) std::abort();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes;
  for (int i = 1; i < argc; ++i) sizes.push_back(std::atoi(argv[i]));
  if (sizes.empty()) sizes = {32, 64, 128, 256, 1000};
  std::printf("| n | dgeev | modal basis | modal / dgeev | blocks | blocks / dgeev | blocks | largest |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (int n : sizes) {
    std::mt19937 rng(static_cast<unsigned>(n));
    std::normal_distribution<double> g;
    Eigen::MatrixXd A(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) A(i, j) = g(rng) / std::sqrt(static_cast<double>(n)) - (i == j ? 1.2 : 0.0);
    const int repeats = n <= 128 ? 15 : n <= 256 ? 7 : 3;
    std::vector<double> te, tm, tb;
    neurospike::BlockDecomposition d;
    for (int r = 0; r < repeats; ++r) {  // interleaved, so that load on the machine hits all three alike
      te.push_back(time_once([&] { eig(A); }));
      neurospike::ModalBasis basis;
      tm.push_back(time_once([&] { neurospike::modal_decomposition(A, basis); }));
      tb.push_back(time_once([&] { d = neurospike::block_decomposition(A); }));
    }
    std::size_t largest = 0;
    for (const auto& b : d.blocks) largest = std::max(largest, static_cast<std::size_t>(b.size));
    const double e = median(te), m = median(tm), b = median(tb);
    std::printf("| %d | %.3g ms | %.3g ms | %.2f | %.3g ms | %.2f | %zu (%s) | %zu |\n", n, 1e3 * e, 1e3 * m, m / e,
                1e3 * b, b / e, d.blocks.size(), neurospike::to_string(d.info), largest);
    std::fflush(stdout);
  }
}
