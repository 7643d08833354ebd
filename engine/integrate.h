// Time integration as PFC does it (Feng & Yuan 2019, Eq. 26-33): central differences with
// velocities at half steps, gravity, and PFC local damping on every degree of freedom.
//
//   F = F_contact + m g                 (gravity inside the damped force: PFC; switchable)
//   F_k <- F_k (1 - alpha sign(F_k v_k))  per component (PFC; or on the vector: F . v)
//   v(t + dt/2) = v(t - dt/2) + F/m dt,   x(t + dt) = x(t) + v(t + dt/2) dt
//   omega(t + dt/2) = omega(t - dt/2) + T/I dt,   theta(t + dt) = theta(t) + omega dt
// (Eq. 33 prints v where omega belongs.) Damping uses the stored mid-step velocity, as PFC.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "core/world.h"

namespace gf {

// Advances bodies and walls by one step, zeroes the force accumulators, refreshes pebble
// positions and the displacement since the last pair-list build. Returns the largest body speed
// after the step (m/s), for the kinematic check.
// Multi-rate: the slow bodies outside the fast set (the others moved on the sub-steps).
double integrate(World& world);

// A scene of disks on one rate, inside one team for the whole step (engine/step.cpp): this
// thread's run of the bodies (world.balance's share, the gather's) advanced by dt and their
// pebbles placed; maxima takes this thread's largest squared speed (m^2/s^2) and halo excess
// (m), to be reduced over the team. No barrier. Then, on one thread after the team,
// finish_disk_step moves the walls, records the halo excess and returns the largest speed (m/s):
// integrate()'s result.
struct DiskMaxima {
  double speed2 = 0.0;
  double halo_excess = -std::numeric_limits<double>::infinity();
};
// Each body's contacts are summed in the pass, after evaluate_disk_contacts_in_team and its
// barrier: the force accumulators untouched.
void gather_and_advance_disks_in_team(World& world, DiskMaxima& maxima);
double finish_disk_step(World& world, const DiskMaxima& maxima);

// Multi-rate, before the sub-steps: kicks the slow partners of the fast set by dt with their
// slow contact force and gravity, undamped (they drift on the sub-steps). With nested sub-steps,
// then loads the coarse level's moving bodies into the compact copy that the coarse gather and
// moves use (RateClasses::CoarseMotion). Team-callable; ends with a barrier.
void kick_slow_partners(World& world);

// Multi-rate, after the sub-steps: PFC local damping of the partners' total force over the step
// (slow, gravity, mean fast), against their mean velocity over the step; then leaves each partner
// at that mean velocity, its end velocity's swing kept for its next kick
// (RateClasses::State::swing_vx).
void damp_slow_partners(World& world);

// Multi-rate: every partner's velocity back to its end-of-step value (restore_end_velocity), for
// a world about to leave the multi-rate scheme.
void restore_end_velocities(World& world);

// Multi-rate, sub-step `substep` (0-based) of the step: kicks and drifts by dt / substeps the
// fast bodies (contact force and gravity, damped) and their slow partners (the fast contacts'
// force, undamped until damp_slow_partners), and places their pebbles for the next sub-step.
void integrate_fast_bodies(World& world, int substep);

// Nested sub-steps (RateClasses::Config::inner_substeps > 1), coarse sub-step `substep`: the fine
// partners' kick by their coarse contacts; the inner sub-steps of the fine level, each evaluating
// its contacts with inner_contacts (the stepper passes the contact stage's
// compute_fine_contact_forces_in_team) before its moves; the coarse fast bodies' and partners'
// kick and drift by dt / substeps; their pebbles placed. Team-callable (orphaned loops).
using InnerContacts = void (*)(World&);
void integrate_nested_sub_step(World& world, int substep, InnerContacts inner_contacts);

// The damping law on one force component (or the force vector's projection), exposed for tests:
// returns force * (1 - alpha sign(force * velocity)).
inline double local_damping(double force, double velocity, double alpha) {
  const double power = force * velocity;
  const double sign = (power > 0.0) - (power < 0.0);
  return force * (1.0 - alpha * sign);
}

}  // namespace gf
