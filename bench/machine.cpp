// `grainflow bench machine`: what this machine delivers, for the roofline in bench/RESULTS.md.
//
// Memory bandwidth is the STREAM triad a[i] = b[i] + s c[i] (24 bytes moved per element, as
// STREAM counts it), on arrays far larger than the caches and on arrays that fit in L2; the
// arithmetic peak is a loop of independent fused multiply-adds the compiler vectorizes. Both at
// each thread count asked for; the best of several repeats (a peak is what the machine can do).
#include "bench/machine.h"

#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <vector>

namespace gf {

namespace {

// Best GB/s of the triad over `repeats` passes of `passes` sweeps each.
double triad_bandwidth(std::size_t elements, int passes, int repeats) {
  std::vector<double> a(elements), b(elements, 1.0), c(elements, 2.0);
  const auto n = static_cast<std::ptrdiff_t>(elements);
  const double scalar = 3.0;
  double best = 0.0;
  for (int r = 0; r < repeats; ++r) {
    const double start = omp_get_wtime();
#pragma omp parallel
    for (int pass = 0; pass < passes; ++pass) {
#pragma omp for schedule(static)
      for (std::ptrdiff_t i = 0; i < n; ++i)
        a[static_cast<std::size_t>(i)] =
            b[static_cast<std::size_t>(i)] + scalar * c[static_cast<std::size_t>(i)];
    }
    const double seconds = omp_get_wtime() - start;
    best = std::max(best, 24.0 * static_cast<double>(elements) * passes / seconds / 1e9);
  }
  if (a[elements / 2] != 7.0) std::fprintf(stderr, "triad: wrong result\n");
  return best;
}

// Best GFLOP/s of independent FMA chains (2 flops each), all threads together.
double fma_peak(int repeats) {
  constexpr int kLanes = 64;  // independent accumulators: enough to hide the FMA latency
  constexpr long kIterations = 20'000'000;
  double best = 0.0, sink = 0.0;
  for (int r = 0; r < repeats; ++r) {
    const double start = omp_get_wtime();
    double total = 0.0;
#pragma omp parallel reduction(+ : total)
    {
      double acc[kLanes];
      for (int l = 0; l < kLanes; ++l)
        acc[l] = 1.0 + 1e-9 * (l + omp_get_thread_num());
      const double x = 0.999999999, y = 1e-10;
      for (long it = 0; it < kIterations / kLanes; ++it)
#pragma omp simd
        for (int l = 0; l < kLanes; ++l)
          acc[l] = acc[l] * x + y;
      for (int l = 0; l < kLanes; ++l)
        total += acc[l];
    }
    const double seconds = omp_get_wtime() - start;
    sink += total;
    const double flops =
        2.0 * static_cast<double>(kIterations / kLanes * kLanes) * omp_get_max_threads();
    best = std::max(best, flops / seconds / 1e9);
  }
  if (sink == 0.0) std::fprintf(stderr, "fma: wrong result\n");
  return best;
}

}  // namespace

void probe_machine(const std::vector<int>& threads) {
  std::printf("machine probe (best of 5):\n");
  std::printf("  %3s %22s %22s %16s\n", "thr", "DRAM triad GB/s", "L2 triad GB/s", "FMA GFLOP/s");
  for (const int t : threads) {
    omp_set_num_threads(t);
    // 3 x 32 MiB (DRAM) and 3 x 64 KiB per thread (L2-resident), each over ~0.2 s.
    const double dram = triad_bandwidth(std::size_t{4} << 20, 5, 5);
    const double cache = triad_bandwidth(std::size_t{8192} * static_cast<std::size_t>(t), 4000, 5);
    const double peak = fma_peak(5);
    std::printf("  %3d %22.1f %22.1f %16.1f\n", t, dram, cache, peak);
  }
}

}  // namespace gf
