// Checkpoints: the complete state of a run in one binary file, so that a run stopped by a signal,
// a crash or on purpose continues with results bit-identical to an uninterrupted run.
//
// File layout (integers and doubles in the writing machine's byte order, checked by a byte-order
// mark; doubles as their IEEE-754 bits, so every value comes back exactly):
//
//   offset  size  field
//   0       8     magic "GFCHKPT\n"
//   8       4     format version (kCheckpointFormatVersion)
//   12      4     byte-order mark 0x01020304
//   16      8     payload length L
//   24      L     payload: sections, each [4-byte tag][u64 length][bytes]
//   24 + L  8     checksum: FNV-1a 64 of bytes [0, 24 + L)
//
// Sections, in this order:
//   META  kind ("run" or "world"), case file path (absolute), FNV-1a 64 of the case file's bytes,
//         step count, simulated time, phase name
//   WRLD  every World member that evolves: all Bodies, Pebbles and Walls columns, the whole pair
//         list (history, forces, colours, gather lists), the cell grid, the particle friction now
//         in force, counters, flags and displacements since the last build. What the case
//         defines (materials, templates, settings) is rebuilt from the case and checked against
//         a few saved values (time step, skin, counts).
//   SCEN  the silo scenario's state (SiloScenario::visit_state): phase, results so far, RNG state,
//         pressure window sums, remaining counts                                   (kind "run")
//   DRVR  the run driver's state (RunDriverState)                                  (kind "run")
//
// A file is written to PATH.tmp, flushed to disk (fsync) and renamed over PATH, so a crash while
// writing never destroys the last good checkpoint. Reading refuses, with a CheckpointError that
// says why, a file that is not a checkpoint, has another format version or byte order, is
// truncated, fails its checksum, or does not match the case it is restored into.
#pragma once

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/world.h"
#include "engine/scenario.h"
#include "engine/step.h"

namespace gf {

inline constexpr std::uint32_t kCheckpointFormatVersion = 5;
// Version 2 lacks the per-pebble halos of the adaptive skin; it is read with uniform halos.
// Version 3 lacks the per-body travel margins of the fast class; every body gets the class's.
// Version 4 lacks the dust partners' pending swings (RateClasses::State::swing_vx); it is read
// without.
inline constexpr std::uint32_t kOldestReadableFormatVersion = 2;

struct CheckpointError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// FNV-1a, 64 bits.
inline constexpr std::uint64_t kFnvOffsetBasis = 14695981039346656037ull;
std::uint64_t fnv1a64(std::span<const unsigned char> bytes, std::uint64_t hash = kFnvOffsetBasis);
std::uint64_t fnv1a64(std::string_view text, std::uint64_t hash = kFnvOffsetBasis);

// The case a checkpoint belongs to: its path and the hash of its bytes when the run read it.
struct CaseIdentity {
  std::string path;  // as given; stored made absolute
  std::uint64_t hash = 0;
};

// Reads a case file's bytes; throws CheckpointError if it cannot be read.
std::string read_case_bytes(const std::string& path);

// The run driver's own state (io/run.cpp): what it needs to write the same files as an
// uninterrupted run.
struct RunDriverState {
  double next_snapshot = 0.0;            // simulated s of the next VTK snapshot
  std::uint64_t next_speed_picture = 0;  // index of the next discharge picture
  std::vector<double> snapshot_times;    // simulated time of every snapshot written so far
  StepProfile profile;                   // per-stage timings and counts so far
  double wall_seconds = 0.0;             // wall-clock spent before this checkpoint
};

struct CheckpointInfo {
  std::string kind;       // "run" or "world"
  std::string case_path;  // absolute
  std::uint64_t case_hash = 0;
  std::uint64_t step_count = 0;
  double time = 0.0;
  std::string phase;  // scenario phase ("" for a world state)
};

// A checkpoint file read and verified (magic, version, byte order, length, checksum, META);
// the other sections are applied by the restore functions.
struct Checkpoint {
  std::string path;
  CheckpointInfo info;
  std::vector<std::pair<std::string, std::vector<unsigned char>>> sections;  // tag, bytes
  std::uint32_t format_version = kCheckpointFormatVersion;
};

Checkpoint read_checkpoint(const std::string& path);

// Throws CheckpointError("... the case file changed since the checkpoint was written") unless
// `hash` is the hash the checkpoint recorded.
void check_case_unchanged(const Checkpoint& checkpoint, std::uint64_t hash);

// A run checkpoint: world, scenario and driver. Atomic (see above); throws CheckpointError.
void write_run_checkpoint(const std::string& path, const CaseIdentity& case_id, const World& world,
                          const SiloScenario& scenario, const RunDriverState& driver);

// Restores a run checkpoint into a world built from the same case and a scenario just
// constructed on it (in that order: the constructor's changes are overwritten). Throws
// CheckpointError if the checkpoint is not a run checkpoint or does not fit the world.
void restore_run_checkpoint(const Checkpoint& checkpoint, World& world, SiloScenario& scenario,
                            RunDriverState& driver);

// A world alone (e.g. the benchmark's cached start states), tied to its case file.
void save_world_state(const std::string& path, const World& world, const std::string& case_path);
// Builds the case's world and restores the state into it. Throws CheckpointError if the file is
// refused or the case file changed since the state was saved, or what load_case throws.
World load_world_state(const std::string& path, const std::string& case_path);

// SIGINT and SIGTERM while a run goes on: the first sets a flag that the run loop polls between
// chunks of steps (it then writes a checkpoint and exits); the handler is reset by that first
// delivery, so a second signal ends the process at once (the last good checkpoint survives).
// The previous handlers come back when the object goes.
class SignalCatcher {
 public:
  SignalCatcher();
  ~SignalCatcher();
  SignalCatcher(const SignalCatcher&) = delete;
  SignalCatcher& operator=(const SignalCatcher&) = delete;
  // The signal received (SIGINT or SIGTERM), or 0.
  static int pending();
};

}  // namespace gf
