// Exact (power-of-two) diagonal scaling of the augmented state, chosen so that the flow's
// rate ||M||_inf, which bounds every Taylor step, reflects the plant and not its units.
#pragma once

#include "neurospike/system.hpp"

#include <vector>

namespace neurospike {

// Exponents e_i of the scaling z_i = 2^e_i z~_i for the states and then the potentials
// (pair-major), n + 2K entries; all zero when scaling would not shorten the flow's rate by
// at least half (so that well-scaled plants take exactly the path they took before).
//
// States: Osborne's balancing of |A| in powers of two (as LAPACK's dgebal does without
// permutations): row and column sums of the off-diagonal part are equalised, which undoes a
// change of units x = D x^ up to a power of two per state. Potentials: scaled up just enough
// that the output they integrate does not set the rate, C_o's row in the scaled states being
// weighed against the states' own rate and the leaks.
std::vector<int> balance_exponents(const System& system);

// The states' part alone, whatever it gains: Osborne's balancing of |A| in powers of two.
// Also the first step of the modal decomposition (modal.hpp), whose eigenvectors it conditions.
std::vector<int> osborne_exponents(const Eigen::MatrixXd& A);

}  // namespace neurospike
