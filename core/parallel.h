// When a loop is worth the thread team; lists built in parallel in serial order; the spinning
// barrier of the dust's sub-step team.
#pragma once

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <thread>
#include <utility>
#include <vector>

#ifndef GRAINFLOW_PARALLEL_MINIMUM
#define GRAINFLOW_PARALLEL_MINIMUM 1024
#endif

namespace gf {

// Loops over fewer items than this run on the calling thread (small scenes, the sub-steps of a
// few dust disks): below it, starting the team and its closing barrier cost more than the split
// saves. Low enough that the paper_clump pack's sub-step lists (a few thousand bodies) are split
// (faster: bench/RESULTS.md, section 3).
inline constexpr std::ptrdiff_t kParallelMinimum = GRAINFLOW_PARALLEL_MINIMUM;

// This thread's share [first, second) of n items in a static split of its team (outside a team
// the whole range): the same share whenever the same team splits the same n.
inline std::pair<std::size_t, std::size_t> thread_share(std::size_t n) {
  const auto team = static_cast<std::size_t>(omp_get_num_threads());
  const auto me = static_cast<std::size_t>(omp_get_thread_num());
  return {n * me / team, n * (me + 1) / team};
}

// Work shares for a team whose cores do not run at one speed: a laptop's performance and
// efficiency cores, or the vCPUs of a shared host (bench/RESULTS.md, section 3). The loops that
// take their ranges from it split them in proportion to the speed each thread showed in those
// loops. A dynamic schedule would balance too, but it interleaves the threads' items and loses
// much of the speed to cache lines moving between the cores. Each thread keeps one contiguous
// range, in the same place in every loop, so its bodies, pebbles and pairs stay in its own cache.
// Which thread computes an item changes no bit: every balanced loop computes each item alone,
// and their reductions are maxima (exact in any order).
class TeamBalance {
 public:
  // This thread's range [first, second) of n items; outside a team, or for a team of another
  // size than the one measured, thread_share's equal split.
  std::pair<std::size_t, std::size_t> share(std::size_t n) const {
    const int team = omp_get_num_threads();
    if (team != team_ || team == 1) return thread_share(n);
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    return {cut_index(n, t), cut_index(n, t + 1)};
  }
  // This thread's time (s) in balanced loops since the last rebalance().
  void add_busy(double seconds) {
    const int t = omp_get_thread_num();
    if (omp_get_num_threads() == team_ && t < team_)
      busy_[static_cast<std::size_t>(t)].seconds += seconds;
  }
  // Between steps, outside a team. Every kPeriod calls each thread's time per unit of work in
  // that window is recorded; its speed is the best of its last kWindows windows, since a thread
  // the system preempted (another program on its core) loses whole time slices, longer than a
  // window, and the best window is its core's own speed. Each share then moves half way towards
  // its speed's fraction. A new team size starts from equal shares.
  void rebalance() {
    if (!enabled_) return;
    const int team = omp_get_max_threads();
    if (team != team_) {
      reset(team);
      return;
    }
    if (team == 1 || ++calls_ < kPeriod) return;
    calls_ = 0;
    const auto threads = static_cast<std::size_t>(team);
    for (std::size_t t = 0; t < threads; ++t) {
      // A thread that saw no balanced work in the window: nothing to measure.
      if (busy_[t].seconds <= 0.0) {
        clear_busy();
        return;
      }
    }
    for (std::size_t t = 0; t < threads; ++t)
      unit_time_[t * kWindows + window_] = busy_[t].seconds / (cut_[t + 1] - cut_[t]);
    window_ = (window_ + 1) % kWindows;
    filled_ = std::min(filled_ + 1, kWindows);
    clear_busy();
    std::vector<double>& share = scratch_;
    share.assign(threads, 0.0);
    double total_speed = 0.0;
    for (std::size_t t = 0; t < threads; ++t) {
      const double* const mine = unit_time_.data() + t * kWindows;
      share[t] = 1.0 / *std::min_element(mine, mine + filled_);  // work per second
      total_speed += share[t];
    }
    const double floor_share = kMinimumShare / team;
    double sum = 0.0;
    for (std::size_t t = 0; t < threads; ++t) {
      share[t] = std::max(floor_share, 0.5 * ((cut_[t + 1] - cut_[t]) + share[t] / total_speed));
      sum += share[t];
    }
    for (std::size_t t = 0; t < threads; ++t)
      cut_[t + 1] = t + 1 == threads ? 1.0 : cut_[t] + share[t] / sum;
  }
  // Fixed shares (fractions of the work, one per thread, summing to 1), kept until
  // set_enabled(true): for tests, and for a comparison of splits.
  void set_shares(const std::vector<double>& shares) {
    reset(static_cast<int>(shares.size()));
    for (std::size_t t = 0; t < shares.size(); ++t)
      cut_[t + 1] = t + 1 == shares.size() ? 1.0 : cut_[t] + shares[t];
    enabled_ = false;
  }
  // Off: equal shares from now on (the benchmark's `gather+equal`); on: measured again.
  void set_enabled(bool enabled) {
    enabled_ = enabled;
    reset(0);
  }
  // The current shares (empty before the first step with a team).
  std::vector<double> shares() const {
    std::vector<double> out;
    for (std::size_t t = 1; t < cut_.size(); ++t)
      out.push_back(cut_[t] - cut_[t - 1]);
    return out;
  }

 private:
  static constexpr int kPeriod = 8;              // steps in a window: a step's timing is noisy
  static constexpr int kWindows = 8;             // windows a thread's speed is the best of
  static constexpr double kMinimumShare = 0.25;  // of an equal share: a stalled core keeps some
  struct alignas(64) Busy {  // one cache line per thread: no false sharing of the clocks
    double seconds = 0.0;
  };
  std::size_t cut_index(std::size_t n, std::size_t t) const {
    if (t == 0) return 0;
    if (t == static_cast<std::size_t>(team_)) return n;
    return std::min(n, static_cast<std::size_t>(cut_[t] * static_cast<double>(n)));
  }
  void reset(int team) {
    team_ = team;
    calls_ = 0;
    cut_.assign(team > 0 ? static_cast<std::size_t>(team) + 1 : 0, 0.0);
    for (int t = 1; t <= team; ++t)
      cut_[static_cast<std::size_t>(t)] = static_cast<double>(t) / team;
    busy_.assign(static_cast<std::size_t>(team), Busy{});
    unit_time_.assign(static_cast<std::size_t>(team) * kWindows, 0.0);
    window_ = filled_ = 0;
  }
  void clear_busy() {
    for (Busy& b : busy_)
      b.seconds = 0.0;
  }
  bool enabled_ = true;
  int team_ = 0;             // the team size the shares are for (0: none yet)
  int calls_ = 0;            // rebalance() calls since the last move
  std::vector<double> cut_;  // team + 1 cumulative fractions, 0 ... 1
  std::vector<Busy> busy_;
  // Per thread, its last kWindows windows' time per unit of work (s), a ring at window_.
  std::vector<double> unit_time_;
  int window_ = 0, filled_ = 0;
  std::vector<double> scratch_;
};

// This thread's run of n items in a team: balance's share, or thread_share's equal split
// without one (the loops that take an optional balance).
inline std::pair<std::size_t, std::size_t> thread_run(const TeamBalance* balance, std::size_t n) {
  return balance ? balance->share(n) : thread_share(n);
}

// A barrier for the threads of the current OpenMP team that waits by spinning. libgomp ends
// every barrier with a futex wake, a system call even when every other thread is spinning on
// the flag, and the dust's sub-steps cross about 110 barriers a step. The thread that arrives
// last releases the others with one store; a waiter that spins long (more threads than cores)
// yields its core. The atomics order every write before the barrier before every read after it,
// as OpenMP's barrier does.
class SpinBarrier {
 public:
  void wait() {
    const int team = omp_get_num_threads();
    if (team == 1) return;
    const unsigned generation = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == static_cast<unsigned>(team)) {
      arrived_.store(0, std::memory_order_relaxed);
      generation_.store(generation + 1, std::memory_order_release);
      return;
    }
    for (int spins = 0; generation_.load(std::memory_order_acquire) == generation; ++spins) {
      if (spins < kSpinsBeforeYield) {
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#endif
      } else {
        std::this_thread::yield();
      }
    }
  }

 private:
  static constexpr int kSpinsBeforeYield = 4096;
  alignas(64) std::atomic<unsigned> arrived_{0};
  alignas(64) std::atomic<unsigned> generation_{0};
};

// The spinning barrier this thread's team waits at in team_barrier(), if its region set one
// (ScopedSpinBarrier), and the nesting level of that region; otherwise OpenMP's.
inline thread_local SpinBarrier* tl_spin_barrier = nullptr;
inline thread_local int tl_spin_barrier_level = -1;

// For the length of a scope, this thread's team_barrier() calls at this parallel level wait at
// `barrier` (one object shared by the team; every thread of the team must set it). A region
// nested inside keeps OpenMP's barriers.
class ScopedSpinBarrier {
 public:
  explicit ScopedSpinBarrier(SpinBarrier& barrier) {
    tl_spin_barrier = &barrier;
    tl_spin_barrier_level = omp_get_level();
  }
  ~ScopedSpinBarrier() {
    tl_spin_barrier = nullptr;
    tl_spin_barrier_level = -1;
  }
  ScopedSpinBarrier(const ScopedSpinBarrier&) = delete;
  ScopedSpinBarrier& operator=(const ScopedSpinBarrier&) = delete;
};

// The barrier of an orphaned stage (loops with nowait): the team's spinning one, or OpenMP's
// (a no-op outside a parallel region).
inline void team_barrier() {
  if (SpinBarrier* barrier = tl_spin_barrier; barrier && omp_get_level() == tl_spin_barrier_level) {
    barrier->wait();
  } else {
#pragma omp barrier
  }
}

// A list built in parallel in the serial order (CSR over n items): each of `team` threads has
// counted its own static range of entries per item in fill[u * n + i]. This turns the counts of
// items [first, last_item) into the places where thread u's entries of item i begin, in thread
// order, from `place` on, and sets start[i] for those items. With `last` (per item, a count of
// entries filled serially after every thread's), those follow the threads' entries of their item
// and `last` becomes their places. Returns the place after the range.
inline std::uint32_t places_in_thread_order(std::uint32_t* fill, std::size_t team, std::size_t n,
                                            std::size_t first, std::size_t last_item,
                                            std::uint32_t place, std::uint32_t* start,
                                            std::uint32_t* last) {
  for (std::size_t i = first; i < last_item; ++i) {
    start[i] = place;
    for (std::size_t u = 0; u < team; ++u) {
      const std::uint32_t count = fill[u * n + i];
      fill[u * n + i] = place;
      place += count;
    }
    if (last) {
      const std::uint32_t count = last[i];
      last[i] = place;
      place += count;
    }
  }
  return place;
}

// Builds a list over `slots` (a CSR: start, entries) in parallel, in the serial order: the items
// [0, items) are split into one static range per thread; each thread counts its items' entries
// per slot (count(k, fill): ++fill[slot] for each entry of item k), the places follow in thread
// order (places_in_thread_order with `last`), placed(total) runs on one thread (resize the
// entries there), and each thread places its items again (fill_item(k, fill): entries[fill[slot]++]
// = ... for each entry). `last` as in places_in_thread_order (nullptr: none). The lists are the
// serial ones at any thread count. fill: scratch, threads x slots + threads.
//
// The places are found in parallel too, each thread over its static range of slots: it sums
// their counts, and after a barrier starts from the sums of the ranges before its own. Found on
// one thread, the places would read every other thread's counts, each line from the other core's
// cache.
template <class Count, class Placed, class FillItem>
void fill_in_thread_order(std::size_t items, std::size_t slots, std::vector<std::uint32_t>& fill,
                          std::uint32_t* start, std::uint32_t* last, Count count, Placed placed,
                          FillItem fill_item) {
  const int threads =
      items > static_cast<std::size_t>(kParallelMinimum) ? omp_get_max_threads() : 1;
  const std::size_t counts = static_cast<std::size_t>(threads) * slots;
  fill.assign(counts + static_cast<std::size_t>(threads), 0);  // the ranges' sums after the counts
#pragma omp parallel num_threads(threads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    const auto team = static_cast<std::size_t>(omp_get_num_threads());
    const std::pair<std::size_t, std::size_t> share = thread_share(items);
    const std::size_t k0 = share.first, k1 = share.second;
    std::uint32_t* const mine = fill.data() + t * slots;
    for (std::size_t k = k0; k < k1; ++k)
      count(k, mine);
#pragma omp barrier
    const std::pair<std::size_t, std::size_t> slot_share = thread_share(slots);
    std::uint32_t* const range_sum = fill.data() + counts;
    if (team > 1) {  // one thread's range starts at 0
      std::uint32_t sum = 0;
      for (std::size_t i = slot_share.first; i < slot_share.second; ++i) {
        for (std::size_t u = 0; u < team; ++u)
          sum += fill[u * slots + i];
        if (last) sum += last[i];
      }
      range_sum[t] = sum;
    }
#pragma omp barrier
    std::uint32_t place = 0;
    for (std::size_t u = 0; u < t; ++u)
      place += range_sum[u];
    const std::uint32_t end = places_in_thread_order(fill.data(), team, slots, slot_share.first,
                                                     slot_share.second, place, start, last);
    if (team == 1) range_sum[0] = end;  // one thread's range is every slot
#pragma omp single
    {
      std::uint32_t total = 0;
      for (std::size_t u = 0; u < team; ++u)
        total += range_sum[u];
      start[slots] = total;
      placed(total);
    }
    // implied barrier: every place found, the entries sized
    for (std::size_t k = k0; k < k1; ++k)
      fill_item(k, mine);
  }
}

}  // namespace gf
