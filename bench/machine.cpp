// `grainflow bench machine`: what this machine delivers, for the roofline in bench/RESULTS.md.
//
// Memory bandwidth is the STREAM triad a[i] = b[i] + s c[i] (24 bytes moved per element, as
// STREAM counts it), on arrays far larger than the caches and on arrays that fit in L2; the
// arithmetic peak is a loop of independent fused multiply-adds the compiler vectorizes. Both at
// each thread count asked for; the best of several repeats (a peak is what the machine can do).
// Then the triad over working sets from L2's size to far beyond the last-level cache, at each
// thread count side by side: the bandwidth a memory-bound step of that size can have, and the
// speed-up that bandwidth allows a second thread (the bound on a pack's 2-thread speed-up).
// Then what a barrier of the team costs; the DRAM bandwidth as the number of arrays swept at once
// grows (a step sweeps many columns together); last, scattered reads of one word per random
// cache line over the same working sets: the rate at which a stage whose bodies lie scattered
// over the pack can fetch their lines.
#include "bench/machine.h"

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <utility>
#include <vector>

#include "core/parallel.h"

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

// Scattered reads: one 8-byte word from each of `reads` cache lines picked at random from a
// working set of `lines` lines, the line indices read from a list as a pair kernel reads its
// pebble indices (independent loads, so the core can keep several misses in flight). Returns the
// best million lines per second over `repeats`, all threads together, each its own part of the
// list. What a stage that touches scattered bodies (the dust's sub-steps) can get per line.
double scattered_lines(std::size_t lines, std::size_t reads, int repeats) {
  constexpr std::size_t kWordsPerLine = 8;
  std::vector<double> data(lines * kWordsPerLine, 1.0);
  std::vector<std::uint32_t> index(reads / 4 * 4);
  std::uint64_t state = 0x2545f4914f6cdd1dull;
  for (std::uint32_t& i : index) {  // xorshift: a fixed, cheap sequence
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    i = static_cast<std::uint32_t>(state % lines);
  }
  reads = index.size();
  const auto n = static_cast<std::ptrdiff_t>(reads);
  double best = 0.0, total = 0.0;
  for (int r = 0; r < repeats; ++r) {
    double sum = 0.0;
    const double start = omp_get_wtime();
    // Four reads per add into the sum, so that its latency does not bound the loads.
#pragma omp parallel for schedule(static) reduction(+ : sum)
    for (std::ptrdiff_t i = 0; i < n; i += 4) {
      const std::uint32_t* const at = index.data() + i;
      const double s0 = data[at[0] * kWordsPerLine], s1 = data[at[1] * kWordsPerLine];
      const double s2 = data[at[2] * kWordsPerLine], s3 = data[at[3] * kWordsPerLine];
      sum += (s0 + s1) + (s2 + s3);
    }
    const double seconds = omp_get_wtime() - start;
    total += sum;
    best = std::max(best, static_cast<double>(reads) / seconds / 1e6);
  }
  if (total != static_cast<double>(reads) * repeats) std::fprintf(stderr, "scattered: wrong sum\n");
  return best;
}

// Many streams at once: `reads` arrays read and `writes` arrays written, each `elements` doubles,
// swept together in blocks of 512 (each block summed over the read arrays into a buffer, then
// written to every written array), as a step's loops sweep the per-body and per-pair columns.
// Best GB/s over `repeats`, a written array counted twice (its line is read for ownership).
double stream_bandwidth(std::size_t elements, int reads, int writes, int repeats) {
  std::vector<std::vector<double>> in(static_cast<std::size_t>(reads),
                                      std::vector<double>(elements, 1.0));
  std::vector<std::vector<double>> out(static_cast<std::size_t>(writes),
                                       std::vector<double>(elements, 0.0));
  const auto n = static_cast<std::ptrdiff_t>(elements);
  double best = 0.0;
  for (int r = 0; r < repeats; ++r) {
    const double start = omp_get_wtime();
#pragma omp parallel
    {
      constexpr std::ptrdiff_t kBlock = 512;
      double sum[kBlock];
      const std::pair<std::size_t, std::size_t> share = thread_share(elements);
      const auto last = static_cast<std::ptrdiff_t>(share.second);
      for (auto block = static_cast<std::ptrdiff_t>(share.first); block < last; block += kBlock) {
        const std::ptrdiff_t count = std::min(kBlock, last - block);
        std::fill(sum, sum + count, 0.0);
        for (const std::vector<double>& column : in) {
          const double* const from = column.data() + block;
#pragma omp simd
          for (std::ptrdiff_t i = 0; i < count; ++i)
            sum[i] += from[i];
        }
        for (std::vector<double>& column : out) {
          double* const to = column.data() + block;
#pragma omp simd
          for (std::ptrdiff_t i = 0; i < count; ++i)
            to[i] = sum[i];
        }
      }
    }
    const double seconds = omp_get_wtime() - start;
    best = std::max(best, 8.0 * static_cast<double>(n) * (reads + 2 * writes) / seconds / 1e9);
  }
  for (const std::vector<double>& column : out)
    if (column[elements / 2] != static_cast<double>(reads))
      std::fprintf(stderr, "streams: wrong result\n");
  return best;
}

// Nanoseconds per barrier of a team of the current size: the engine's spinning barrier (the dust
// sub-steps' stages wait at it, core/parallel.h) and OpenMP's; the best of `repeats` runs of
// `count` barriers each.
struct BarrierCost {
  double spin_ns, openmp_ns;
};
BarrierCost barrier_cost(int count, int repeats) {
  BarrierCost best{1e30, 1e30};
  for (int r = 0; r < repeats; ++r) {
    SpinBarrier barrier;
    double start = omp_get_wtime();
#pragma omp parallel
    {
      ScopedSpinBarrier waits_at(barrier);
      for (int i = 0; i < count; ++i)
        team_barrier();
    }
    best.spin_ns = std::min(best.spin_ns, (omp_get_wtime() - start) / count * 1e9);
    start = omp_get_wtime();
#pragma omp parallel
    for (int i = 0; i < count; ++i) {
#pragma omp barrier
    }
    best.openmp_ns = std::min(best.openmp_ns, (omp_get_wtime() - start) / count * 1e9);
  }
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
  // Working sets in MiB: the ball pack's arrays are about 11 MB, the clump pack's 26 MB, the
  // 1M-body scaling pack's about 490 MB (bench/RESULTS.md, section 3).
  constexpr double kWorkingSetMiB[] = {0.75, 3.0, 6.0, 12.0, 24.0, 48.0, 96.0, 384.0};
  // One table: a row per working set, a column per thread count, and the last over the first.
  auto by_working_set = [&](const char* title, auto measure) {
    std::printf("%s (best of 5%s):\n", title,
                threads.size() > 1 ? "; last column: last thread count over first" : "");
    std::printf("  %14s", "working set");
    for (const int t : threads)
      std::printf(" %9d thr", t);
    if (threads.size() > 1) std::printf(" %10s", "ratio");
    std::printf("\n");
    for (const double mib : kWorkingSetMiB) {
      std::printf("  %10.2f MiB", mib);
      double first = 0.0, last = 0.0;
      for (const int t : threads) {
        omp_set_num_threads(t);
        last = measure(mib * 1024.0 * 1024.0);
        if (first == 0.0) first = last;
        std::printf(" %13.1f", last);
      }
      if (threads.size() > 1) std::printf(" %10.2f", last / first);
      std::printf("\n");
    }
  };
  by_working_set("triad by working set, GB/s", [](double bytes) {
    const auto elements = static_cast<std::size_t>(bytes / 24.0);  // the three arrays together
    // Passes for about 2 GB moved per repeat: long enough to time, short enough for the table.
    const int passes = std::max(3, static_cast<int>(2e9 / (24.0 * static_cast<double>(elements))));
    return triad_bandwidth(elements, passes, 5);
  });
  for (const int t : threads) {
    if (t < 2) continue;
    omp_set_num_threads(t);
    const BarrierCost cost = barrier_cost(100000, 5);
    std::printf(
        "barrier of %d threads (best of 5 runs of 100000): spinning %.0f ns, OpenMP's %.0f ns\n", t,
        cost.spin_ns, cost.openmp_ns);
  }
  // The disk kernel sweeps 7 columns a pair, the disk pass about 15 a body (bench/RESULTS.md,
  // section 3): the DRAM bandwidth with that many streams at once.
  std::printf("streams from DRAM (read + written arrays of 3M doubles each, best of 3), GB/s:\n");
  std::printf("  %14s", "arrays");
  for (const int t : threads)
    std::printf(" %9d thr", t);
  std::printf("\n");
  constexpr int kStreams[][2] = {{2, 1}, {4, 3}, {6, 4}, {9, 6}, {16, 8}};
  for (const auto& [reads, writes] : kStreams) {
    std::printf("  %6d + %-6d", reads, writes);
    for (const int t : threads) {
      omp_set_num_threads(t);
      std::printf(" %13.1f", stream_bandwidth(std::size_t{3} << 20, reads, writes, 3));
    }
    std::printf("\n");
  }
  by_working_set("scattered line reads by working set, million lines/s", [](double bytes) {
    return scattered_lines(static_cast<std::size_t>(bytes / 64.0), std::size_t{1} << 24,
                           5);  // 16.8 M reads, ~0.1 s each
  });
}

}  // namespace gf
