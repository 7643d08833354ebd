#include "engine/step.h"

#include <omp.h>

#include <algorithm>

#include "broadphase/broadphase.h"
#include "contact/forces.h"
#include "engine/integrate.h"
#include "engine/parallel.h"

namespace gf {

namespace {

class StageTimer {
 public:
  StageTimer(StepProfile* profile, Stage stage, bool substep = false)
      : profile_(profile),
        stage_(stage),
        substep_(substep),
        start_(profile ? omp_get_wtime() : 0.0) {}
  ~StageTimer() {
    if (!profile_) return;
    const double seconds = omp_get_wtime() - start_;
    profile_->seconds[static_cast<int>(stage_)] += seconds;
    if (substep_) profile_->substep_seconds[static_cast<int>(stage_)] += seconds;
  }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

 private:
  StepProfile* profile_;
  Stage stage_;
  bool substep_;
  double start_;
};

}  // namespace

StepReport step(World& world, StepProfile* profile) {
  StepReport report;
  {
    StageTimer timer(profile, Stage::broadphase);
    if (!pair_list_stale(world) && world.pairs_refresh_needed) {
      refresh_pair_list(world);
      prepare_force_accumulation(world);
    }
    if (pair_list_stale(world)) {
      if (world.settings.sort_interval > 0 && world.rebuild_count > 0 &&
          world.rebuild_count % static_cast<std::uint64_t>(world.settings.sort_interval) == 0)
        sort_bodies_spatially(world);  // keeps memory traffic local; history follows
      rebuild_pair_list(world);
      prepare_force_accumulation(world);
      report.rebuilt = true;
      if (profile) ++profile->rebuilds;
    }
  }
  {
    StageTimer timer(profile, Stage::forces);
    compute_contact_forces(world);  // multi-rate: the contacts among slow bodies
  }
  if (world.rates.active) {
    // The fast class's sub-steps; the slow bodies they touch move with them, after the kick of
    // their own slow contacts. One thread team for the whole loop, its stages orphaned loops:
    // 3 barriers a sub-step instead of 5 teams started (bench/RESULTS.md, section 3, session 5:
    // no change within the noise on its own). Each stage ends at a barrier, so the first
    // thread's clock times it.
    const RateClasses& rc = world.rates;
    auto sub_steps = [&](StepProfile* mine) {
      {
        StageTimer timer(mine, Stage::integrate, true);
        kick_slow_partners(world);
      }
      const bool nested = rc.inner_substeps > 1;
      for (int k = 0; k < rc.substeps; ++k) {
        {
          StageTimer timer(mine, Stage::forces, true);
          nested ? compute_coarse_contact_forces(world) : compute_fast_contact_forces(world);
        }
        // Nested: the inner sub-steps' contacts are timed here, with the motion they overlap.
        StageTimer timer(mine, Stage::integrate, true);
        nested ? integrate_nested_sub_step(world, k) : integrate_fast_bodies(world, k);
      }
      StageTimer timer(mine, Stage::integrate, true);
      damp_slow_partners(world);
    };
    // Without a team (one thread, or a small fast set) the orphaned loops run on this thread
    // alone. A team of one would not do: libgomp ends every barrier with a futex wake, a system
    // call even with nobody waiting (strace: 110 a step on the paper_clump pack), and the
    // one-thread small_clump run spent 10 % of its time in the kernel doing them.
    const bool team = omp_get_max_threads() > 1 &&
                      static_cast<std::ptrdiff_t>(rc.active_fast_pairs.size() +
                                                  rc.fast_gather_bodies.size()) > kParallelMinimum;
    if (team) {
      SpinBarrier barrier;  // the team's stages wait here, not at libgomp's barriers
#pragma omp parallel
      {
        ScopedSpinBarrier waits_at(barrier);
        sub_steps(omp_get_thread_num() == 0 ? profile : nullptr);
      }
    } else {
      sub_steps(profile);
    }
  }
  {
    StageTimer timer(profile, Stage::integrate);
    report.max_speed = integrate(world);
  }
  world.balance.rebalance();  // the threads' shares of the next steps, from this one's clocks
  const RateClasses& rc = world.rates;
  report.travel_per_radius =
      rc.active
          ? std::max(rc.slow_max_speed * world.settings.dt / rc.slow_min_radius,
                     (rc.inner_substeps > 1 ? rc.fast_max_travel
                                            : rc.fast_max_speed * world.settings.dt / rc.substeps) /
                         rc.fast_min_radius)
          : report.max_speed * world.settings.dt / world.min_pebble_radius;
  world.time += world.settings.dt;
  ++world.step_count;
  if (profile) ++profile->steps;
  return report;
}

StepReport advance(World& world, std::uint64_t steps, StepProfile* profile) {
  StepReport report;
  for (std::uint64_t k = 0; k < steps; ++k)
    report = step(world, profile);
  return report;
}

}  // namespace gf
