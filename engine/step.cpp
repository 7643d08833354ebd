#include "engine/step.h"

#include <omp.h>

#include <algorithm>

#include "broadphase/broadphase.h"
#include "contact/forces.h"
#include "engine/integrate.h"

namespace gf {

namespace {

class StageTimer {
 public:
  StageTimer(StepProfile* profile, Stage stage)
      : profile_(profile), stage_(stage), start_(profile ? omp_get_wtime() : 0.0) {}
  ~StageTimer() {
    if (profile_) profile_->seconds[static_cast<int>(stage_)] += omp_get_wtime() - start_;
  }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

 private:
  StepProfile* profile_;
  Stage stage_;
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
    // The fast class's sub-steps; the slow bodies they touch move with them, after the kick
    // of their own slow contacts.
    {
      StageTimer timer(profile, Stage::integrate);
      kick_slow_partners(world);
    }
    for (int k = 0; k < world.rates.substeps; ++k) {
      {
        StageTimer timer(profile, Stage::forces);
        compute_fast_contact_forces(world);
      }
      StageTimer timer(profile, Stage::integrate);
      integrate_fast_bodies(world, k);
    }
    StageTimer timer(profile, Stage::integrate);
    damp_slow_partners(world);
  }
  {
    StageTimer timer(profile, Stage::integrate);
    report.max_speed = integrate(world);
  }
  const RateClasses& rc = world.rates;
  report.travel_per_radius =
      rc.active ? std::max(rc.slow_max_speed * world.settings.dt / rc.slow_min_radius,
                           rc.fast_max_speed * world.settings.dt / rc.substeps / rc.fast_min_radius)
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
