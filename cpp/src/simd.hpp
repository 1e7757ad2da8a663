// Two doubles in one register (SSE2 on x86-64, NEON on AArch64) via GCC/Clang vector
// extensions: the engine's small kernels run two independent sums per instruction.
// Arithmetic is lane-wise IEEE, so a kernel written with V2 gives the same bits as the same
// sums written with scalars, on any machine; no flags beyond the baseline ISA are needed.
#pragma once

#include <cstring>

namespace neurospike {
namespace simd {

typedef double V2 __attribute__((vector_size(16)));
typedef long long V2i __attribute__((vector_size(16)));

inline V2 load2(const double* p) {
  V2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline void store2(double* p, V2 v) { std::memcpy(p, &v, sizeof v); }

inline V2 splat(double a) { return V2{a, a}; }

inline V2 abs2(V2 x) {
  const V2i mask = {0x7fffffffffffffffLL, 0x7fffffffffffffffLL};
  return reinterpret_cast<V2>(reinterpret_cast<V2i>(x) & mask);
}

// Lane-wise std::max(a, b): b where a < b, else a (so a NaN in b is dropped, as std::max does).
// SSE2's maxpd(b, a) is exactly that; the generic form compiles to a compare and a blend.
inline V2 max2(V2 a, V2 b) {
#if defined(__SSE2__)
  return __builtin_ia32_maxpd(b, a);
#else
  return a < b ? b : a;
#endif
}

inline double hmax(V2 a) { return a[0] < a[1] ? a[1] : a[0]; }

}  // namespace simd
}  // namespace neurospike
