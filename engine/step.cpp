#include "engine/step.h"

#include <omp.h>

#include <algorithm>

#include "broadphase/broadphase.h"
#include "broadphase/fast_pairs.h"
#include "broadphase/near_pairs.h"
#include "contact/forces.h"
#include "core/parallel.h"
#include "engine/integrate.h"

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

// The step's contacts and motion stage by stage, each stage's loops in a team of their own (the
// multi-rate sub-steps in one team for all of them).
void step_in_stages(World& world, StepProfile* profile, StepReport& report) {
  {
    StageTimer timer(profile, Stage::forces);
    compute_contact_forces(world);  // multi-rate: the contacts among slow bodies
  }
  if (world.rates.config.active) {
    // The fast class's sub-steps; the slow bodies they touch move with them, after the kick of
    // their own slow contacts. One thread team for the whole loop, its stages orphaned loops:
    // 3 barriers a sub-step instead of 5 teams started. Each stage ends at a barrier, so the
    // first thread's clock times it.
    const RateClasses& rc = world.rates;
    auto sub_steps = [&](StepProfile* mine) {
      {
        StageTimer timer(mine, Stage::integrate, true);
        kick_slow_partners(world);
      }
      const bool nested = rc.config.inner_substeps > 1;
      for (int k = 0; k < rc.config.substeps; ++k) {
        {
          StageTimer timer(mine, Stage::forces, true);
          nested ? compute_coarse_contact_forces(world) : compute_fast_contact_forces(world);
        }
        // Nested: the inner sub-steps' contacts are timed here, with the motion they overlap.
        StageTimer timer(mine, Stage::integrate, true);
        nested ? integrate_nested_sub_step(world, k, compute_fine_contact_forces_in_team)
               : integrate_fast_bodies(world, k);
      }
      StageTimer timer(mine, Stage::integrate, true);
      damp_slow_partners(world);
    };
    // Without a team (one thread, or a small fast set) the orphaned loops run on this thread
    // alone. A team of one would not do: libgomp ends every barrier with a futex wake, a system
    // call even with nobody waiting, and a one-thread run would spend much of its time on them.
    const bool team =
        omp_get_max_threads() > 1 &&
        static_cast<std::ptrdiff_t>(rc.lists.active_fast_pairs.size() +
                                    rc.lists.fast_gather_bodies.size()) > kParallelMinimum;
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
}

// Disks on one rate: the contacts and the motion in one team, its stages orphaned loops with
// one spinning barrier between them (evaluate, then gather), where step_in_stages starts and
// joins two teams with four of libgomp's barriers (faster on the disk packs: bench/RESULTS.md,
// section 3). Each body sums its contacts in the pass that moves it. The first thread's
// clock times the stages.
void step_disks_in_one_team(World& world, StepProfile* profile, StepReport& report) {
  if (!world.list_state.accumulation_ready) prepare_force_accumulation(world);
  const DiskMaxima none;
  double max_speed2 = none.speed2, max_excess = none.halo_excess;
  SpinBarrier barrier;
#pragma omp parallel reduction(max : max_speed2, max_excess)
  {
    ScopedSpinBarrier waits_at(barrier);
    StepProfile* const mine = omp_get_thread_num() == 0 ? profile : nullptr;
    DiskMaxima own;
    {
      StageTimer timer(mine, Stage::forces);
      evaluate_disk_contacts_in_team(world);
    }
    {
      // The accumulation is timed with the integration it is fused into.
      StageTimer timer(mine, Stage::integrate);
      gather_and_advance_disks_in_team(world, own);
    }
    max_speed2 = own.speed2;
    max_excess = own.halo_excess;
  }
  {
    StageTimer timer(profile, Stage::forces);
    sum_wall_forces(world);
  }
  StageTimer timer(profile, Stage::integrate);
  report.max_speed = finish_disk_step(world, {max_speed2, max_excess});
}

}  // namespace

bool rebuild_fast_pairs_and_lists(World& world) {
  std::size_t old_pairs = 0;
  if (!rebuild_fast_pairs_if_enough(world, old_pairs)) return false;
  // A restored world has no per-body lists yet: all of them, as after a full build.
  if (world.list_state.accumulation_ready)
    prepare_after_fast_rebuild(world, old_pairs);
  else
    prepare_force_accumulation(world);
  return true;
}

bool find_pairs(World& world) {
  bool rebuilt = false;
  if (!pair_list_stale(world) && world.list_state.pairs_refresh_needed) {
    refresh_pair_list(world);
    prepare_force_accumulation(world);
  }
  // The fast pairs alone when nothing else needs a new list (multi-rate); else a full build.
  if (pair_list_stale(world) && !rebuild_fast_pairs_and_lists(world)) {
    if (world.settings.sort_interval > 0 && world.progress.rebuild_count > 0 &&
        world.progress.rebuild_count % static_cast<std::uint64_t>(world.settings.sort_interval) ==
            0)
      sort_bodies_spatially(world);  // keeps memory traffic local; history follows
    rebuild_pair_list(world);
    prepare_force_accumulation(world);
    rebuilt = true;
  }
  // A dust disk squeezed out of a pore since the last build takes the inner level now.
  if (mark_new_fast_movers(world)) remake_nested_lists(world);
  if (uses_near_pairs(world)) {
    if (!world.list_state.accumulation_ready) prepare_force_accumulation(world);
    update_near_pairs(world);
  }
  return rebuilt;
}

StepReport step(World& world, StepProfile* profile) {
  StepReport report;
  {
    StageTimer timer(profile, Stage::broadphase);
    report.rebuilt = find_pairs(world);
    if (report.rebuilt && profile) ++profile->rebuilds;
  }
  if (gathers_disks_in_step_team(world))
    step_disks_in_one_team(world, profile, report);
  else
    step_in_stages(world, profile, report);
  world.balance.rebalance();  // the threads' shares of the next steps, from this one's clocks
  const RateClasses& rc = world.rates;
  report.travel_per_radius =
      rc.config.active
          ? std::max(rc.stats.slow_max_speed * world.settings.dt / rc.config.slow_min_radius,
                     (rc.config.inner_substeps > 1
                          ? rc.stats.fast_max_travel
                          : rc.stats.fast_max_speed * world.settings.dt / rc.config.substeps) /
                         rc.config.fast_min_radius)
          : report.max_speed * world.settings.dt / world.scene.min_pebble_radius;
  world.progress.time += world.settings.dt;
  ++world.progress.step_count;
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
