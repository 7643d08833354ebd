// Checkpoint and restart (io/checkpoint.h): the grainflow binary runs a reduced small_ball case
// uninterrupted, then stopped (--stop-after-steps, SIGINT, SIGTERM, SIGKILL after a periodic
// checkpoint) and resumed with --resume; the resumed results (summary.json without its
// wall-clock keys, pressure.csv, discharge.csv, every VTK file and series.pvd) must equal the
// uninterrupted run's byte for byte, at 1 and at 2 threads. Damaged, foreign and stale
// checkpoints must be refused with a message that says why and exit code 2.
#include <fcntl.h>
#include <omp.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "engine/scenario.h"
#include "io/case.h"
#include "io/checkpoint.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif
#ifndef GRAINFLOW_BINARY
#define GRAINFLOW_BINARY "grainflow"
#endif

extern char** environ;

namespace fs = std::filesystem;
using nlohmann::json;
using namespace gf;

namespace {

bool sanitized() {
  return std::getenv("GRAINFLOW_SANITIZED") != nullptr;
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  REQUIRE(in.good());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << bytes;
  REQUIRE(out.good());
}

// A fresh folder per test case (test cases may run in parallel processes). Also makes idle
// OpenMP threads sleep instead of spinning (unless the caller chose otherwise): these runs are
// short, and with more threads than free cores (parallel ctest, other jobs) spinning threads
// make a 1-second run take minutes. The results do not depend on it.
fs::path work_dir(const std::string& name) {
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 0);
  const fs::path dir = fs::temp_directory_path() /
                       ("grainflow_checkpoint_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// small_ball with 300 disks (fill, settle and discharge in about 30000 steps, a second).
fs::path write_case(const fs::path& dir) {
  json c = json::parse(read_file(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_ball.json"));
  c["generation"][0]["count"] = sanitized() ? 120 : 300;
  const fs::path path = dir / "case.json";
  write_file(path, c.dump(2));
  return path;
}

struct Result {
  int code = -1;
  std::string err;  // stderr
};

// Runs the binary with the arguments through the shell; stderr is captured.
Result grainflow(const fs::path& dir, const std::string& args) {
  const fs::path err = dir / "stderr.txt";
  const std::string command =
      std::string(GRAINFLOW_BINARY) + " " + args + " > /dev/null 2> '" + err.string() + "'";
  INFO(command);
  const int status = std::system(command.c_str());
  REQUIRE(WIFEXITED(status));
  Result r;
  r.code = WEXITSTATUS(status);
  r.err = read_file(err);
  return r;
}

std::string run_args(const fs::path& case_path, const fs::path& out, int threads) {
  return "run '" + case_path.string() + "' --out '" + out.string() +
         "' --quiet --no-pictures --threads " + std::to_string(threads);
}

std::string resume_args(const fs::path& out, int threads) {
  return "run --resume '" + out.string() + "' --quiet --no-pictures --threads " +
         std::to_string(threads);
}

json summary_without_timing(const fs::path& out) {
  json s = json::parse(read_file(out / "summary.json"));
  for (const char* key : {"wall_clock_seconds", "steps_per_second", "stage_seconds"}) {
    REQUIRE(s.contains(key));
    s.erase(key);
  }
  return s;
}

// Everything a run writes, compared byte for byte (the summary without its wall-clock keys).
void require_same_results(const fs::path& expected, const fs::path& actual) {
  INFO("expected " << expected.string() << ", actual " << actual.string());
  CHECK(summary_without_timing(actual) == summary_without_timing(expected));
  for (const char* file : {"pressure.csv", "discharge.csv"}) {
    INFO(file);
    CHECK(read_file(actual / file) == read_file(expected / file));
  }
  std::vector<std::string> names_expected, names_actual;
  for (const auto& e : fs::directory_iterator(expected / "vtk"))
    names_expected.push_back(e.path().filename().string());
  for (const auto& e : fs::directory_iterator(actual / "vtk"))  // not what a crash left
    if (e.path().extension() != ".tmp") names_actual.push_back(e.path().filename().string());
  std::sort(names_expected.begin(), names_expected.end());
  std::sort(names_actual.begin(), names_actual.end());
  REQUIRE(names_actual == names_expected);
  REQUIRE(names_expected.size() > 10);
  std::size_t differing = 0;
  for (const std::string& name : names_expected)
    if (read_file(actual / "vtk" / name) != read_file(expected / "vtk" / name)) {
      UNSCOPED_INFO("differs: vtk/" << name);
      ++differing;
    }
  CHECK(differing == 0);
  CHECK_FALSE(fs::exists(actual / "checkpoint.bin"));  // a completed run leaves none
}

// Steps at which the phases began in an uninterrupted run (from its summary).
struct PhaseSteps {
  std::uint64_t settle = 0, discharge = 0, total = 0;
};
PhaseSteps phase_steps(const fs::path& out) {
  const json s = json::parse(read_file(out / "summary.json"));
  const double dt = s["time_step"].get<double>();
  PhaseSteps p;
  p.settle = static_cast<std::uint64_t>(std::llround(s["fill_end_time"].get<double>() / dt));
  p.discharge =
      static_cast<std::uint64_t>(std::llround(s["discharge_start_time"].get<double>() / dt));
  p.total = s["steps"].get<std::uint64_t>();
  REQUIRE(0 < p.settle);
  REQUIRE(p.settle < p.discharge);
  REQUIRE(p.discharge < p.total);
  return p;
}

pid_t spawn_grainflow(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> all = {GRAINFLOW_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all)
    argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  REQUIRE(rc == 0);
  return pid;
}

// Waits (up to a minute) until `file` exists; false if the child ended first.
bool wait_for_file(pid_t pid, const fs::path& file) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < until) {
    if (fs::exists(file)) return true;
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

// The in-process tests run on one thread: this process's OpenMP threads spin while idle, and with
// other jobs on the cores that makes them crawl (thread independence is the binary tests' job).
class OneThread {
 public:
  OneThread() : before_(omp_get_max_threads()) { omp_set_num_threads(1); }
  ~OneThread() { omp_set_num_threads(before_); }
  OneThread(const OneThread&) = delete;
  OneThread& operator=(const OneThread&) = delete;

 private:
  int before_;
};

int wait_exit_code(pid_t pid, bool* signalled = nullptr) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  if (signalled) *signalled = WIFSIGNALED(status);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

}  // namespace

TEST_CASE(
    "checkpoint: runs stopped in the fill, at phase changes and in the discharge and "
    "resumed equal an uninterrupted run bit for bit, at 1 and 2 threads",
    "[checkpoint]") {
  const fs::path dir = work_dir("resume");
  const fs::path case_path = write_case(dir);
  const fs::path full[3] = {{}, dir / "full_1", dir / "full_2"};
  for (int threads : {1, 2})
    REQUIRE(grainflow(dir, run_args(case_path, full[threads], threads)).code == 0);
  // Same steps at any thread count (the engine is bitwise thread-independent).
  const PhaseSteps steps = phase_steps(full[1]);
  {
    json one = summary_without_timing(full[1]), two = summary_without_timing(full[2]);
    one.erase("threads");
    two.erase("threads");
    CHECK(one == two);
  }

  struct Plan {
    const char* name;
    int threads[3];             // per session: first run, first resume, last resume
    std::uint64_t stop[2];      // --stop-after-steps of the first two sessions
    const char* stop_phase[2];  // where they stop
  };
  const Plan plans[] = {
      {"inside the fill and the discharge, 1 thread",
       {1, 1, 1},
       {steps.settle / 2, (steps.discharge + steps.total) / 2},
       {"(fill)", "(discharge)"}},
      {"inside the fill and the discharge, 2 threads",
       {2, 2, 2},
       {steps.settle / 2, (steps.discharge + steps.total) / 2},
       {"(fill)", "(discharge)"}},
      // Right at the phase changes (the chunk that ends with an event), across thread counts.
      {"at the start of settle and of the discharge, 1 -> 2 -> 1 threads",
       {1, 2, 1},
       {steps.settle, steps.discharge},
       {"(settle)", "(discharge)"}},
  };
  for (const Plan& plan : plans) {
    INFO(plan.name);
    const fs::path out = dir / "part";
    fs::remove_all(out);
    Result r = grainflow(dir, run_args(case_path, out, plan.threads[0]) + " --stop-after-steps " +
                                  std::to_string(plan.stop[0]));
    INFO(r.err);
    REQUIRE(r.code == 3);
    CHECK_THAT(r.err, Catch::Contains(plan.stop_phase[0]));
    CHECK_THAT(r.err, Catch::Contains("grainflow run --resume"));
    REQUIRE(fs::exists(out / "checkpoint.bin"));
    {
      // The results so far are written and marked incomplete, with where the run stopped.
      const json partial = json::parse(read_file(out / "summary.json"));
      CHECK(partial.at("complete") == false);
      CHECK(partial.at("stopped_at").at("step") == partial.at("steps"));
      CHECK_THAT(plan.stop_phase[0],
                 Catch::Contains(partial.at("stopped_at").at("phase").get<std::string>()));
      CHECK(fs::exists(out / "pressure.csv"));
      CHECK(fs::exists(out / "discharge.csv"));
    }
    r = grainflow(dir, resume_args(out, plan.threads[1]) + " --stop-after-steps " +
                           std::to_string(plan.stop[1]));
    INFO(r.err);
    REQUIRE(r.code == 3);
    CHECK_THAT(r.err, Catch::Contains(plan.stop_phase[1]));
    r = grainflow(dir, resume_args(out, plan.threads[2]));
    INFO(r.err);
    REQUIRE(r.code == 0);
    require_same_results(full[plan.threads[2]], out);
    const json final_summary = json::parse(read_file(out / "summary.json"));
    CHECK(final_summary.at("complete") == true);
    CHECK_FALSE(final_summary.contains("stopped_at"));
  }

  {
    INFO("periodic checkpoints (here after every chunk) leave the results unchanged");
    const fs::path out = dir / "periodic";
    const Result r = grainflow(dir, run_args(case_path, out, 2) + " --checkpoint-every 1e-9");
    REQUIRE(r.code == 0);
    require_same_results(full[2], out);
  }
  fs::remove_all(dir);
}

TEST_CASE(
    "checkpoint: SIGINT and SIGTERM write a checkpoint and exit 130 or 143, after a crash "
    "(SIGKILL) the last periodic checkpoint resumes, and all equal the uninterrupted run",
    "[checkpoint]") {
  const fs::path dir = work_dir("signals");
  const fs::path case_path = write_case(dir);
  const fs::path full = dir / "full";
  REQUIRE(grainflow(dir, run_args(case_path, full, 2)).code == 0);

  struct Case {
    int signal;
    int expected_code;
    bool periodic;  // --checkpoint-every: wait for the first periodic checkpoint, then signal
  };
  for (const Case& c :
       {Case{SIGINT, 130, false}, Case{SIGTERM, 143, false}, Case{SIGKILL, -SIGKILL, true}}) {
    INFO("signal " << c.signal);
    const fs::path out = dir / ("sig_" + std::to_string(c.signal));
    std::vector<std::string> args = {"run",           case_path.string(), "--out", out.string(),
                                     "--no-pictures", "--threads",        "2"};
    if (c.periodic) {
      args.push_back("--checkpoint-every");
      args.push_back("0.05");
    }
    const fs::path log = dir / ("log_" + std::to_string(c.signal) + ".txt");
    const pid_t pid = spawn_grainflow(args, log);
    // Started: the first snapshot is written after the first chunk of steps (or, for the crash,
    // the first periodic checkpoint exists).
    const bool started =
        wait_for_file(pid, c.periodic ? out / "checkpoint.bin" : out / "vtk" / "series.pvd");
    if (!started) ::kill(pid, SIGKILL);
    REQUIRE(started);
    REQUIRE(::kill(pid, c.signal) == 0);
    bool signalled = false;
    const int code = wait_exit_code(pid, &signalled);
    const std::string err = read_file(log);
    INFO(err);
    REQUIRE(code == c.expected_code);
    REQUIRE(fs::exists(out / "checkpoint.bin"));
    if (!c.periodic) {
      CHECK_FALSE(signalled);
      CHECK_THAT(err, Catch::Contains("checkpoint"));
      CHECK_THAT(err, Catch::Contains("grainflow run --resume '" + out.string() + "'"));
    }
    const Result r = grainflow(dir, resume_args(out, 2));
    INFO(r.err);
    REQUIRE(r.code == 0);
    require_same_results(full, out);
  }
  fs::remove_all(dir);
}

TEST_CASE(
    "checkpoint: corrupt, truncated, foreign and stale checkpoints are refused with exit "
    "code 2 and a clear message",
    "[checkpoint]") {
  const fs::path dir = work_dir("refused");
  const fs::path case_path = write_case(dir);
  const fs::path out = dir / "out";
  REQUIRE(grainflow(dir, run_args(case_path, out, 1) + " --stop-after-steps 2000").code == 3);
  const fs::path file = out / "checkpoint.bin";
  const std::string good = read_file(file);
  REQUIRE(good.size() > 1000);
  const std::string partial_summary = read_file(out / "summary.json");  // the results so far

  auto refused = [&](const std::string& bytes, const std::string& message) {
    INFO("expecting: " << message);
    write_file(file, bytes);
    const Result r = grainflow(dir, resume_args(out, 1));
    INFO(r.err);
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("cannot resume"));
    CHECK_THAT(r.err, Catch::Contains(message));
    const bool untouched = read_file(file) == bytes;  // a refused checkpoint is left as it was
    CHECK(untouched);
    CHECK(read_file(out / "summary.json") == partial_summary);  // and no results are written
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x20);
  refused(flipped, "corrupt (checksum mismatch)");
  std::string last = good;
  last.back() = static_cast<char>(last.back() ^ 0x01);  // the checksum itself
  refused(last, "corrupt (checksum mismatch)");
  refused(good.substr(0, good.size() / 3), "truncated");
  refused(good.substr(0, good.size() - 1), "truncated");
  refused(good.substr(0, 10), "truncated");
  refused(good + "x", "unexpected bytes");
  refused("", "truncated");
  std::string magic = good;
  magic[0] = 'X';
  refused(magic, "not a grainflow checkpoint");
  refused("{\"name\": \"not a checkpoint\"}\n", "not a grainflow checkpoint");
  std::string version = good;
  version[8] = static_cast<char>(version[8] + 1);
  refused(version, "format version");

  // A world state (the benchmark's cached packs) is not a run.
  {
    const CaseDef def = parse_case_text(read_file(case_path), case_path.string());
    const World world = build_case_world(def, nullptr);
    const fs::path state = dir / "world.state";
    save_world_state(state.string(), world, case_path.string());
    refused(read_file(state), "not a run");
  }

  // The case file changed: refused, and accepted again once it is back.
  write_file(file, good);
  const std::string original = read_file(case_path);
  write_file(case_path, original + " ");
  Result r = grainflow(dir, resume_args(out, 1));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("the case file changed since the checkpoint was written"));
  fs::rename(case_path, dir / "moved.json");
  r = grainflow(dir, resume_args(out, 1));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("cannot open the case file"));
  fs::rename(dir / "moved.json", case_path);
  write_file(case_path, original);

  // Bad command lines.
  r = grainflow(dir, "run '" + case_path.string() + "' --resume '" + out.string() + "'");
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("give no case file"));
  r = grainflow(dir, "run --resume '" + (dir / "nowhere").string() + "'");
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("no checkpoint in"));
  r = grainflow(dir, resume_args(out, 1) + "x");  // "--threads 1x"
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("--threads takes a whole number, got '1x'"));
  r = grainflow(dir, resume_args(out, 1) + " --checkpoint-every 10s");
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("--checkpoint-every (seconds) takes a plain number"));
  r = grainflow(dir, "bench ball --steps -5");  // refused before any pack is read
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("--steps takes a whole number from 1 up, got -5"));
  r = grainflow(dir, "bench ball --substeps 4x2y");
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("--substeps (N or NxM items) takes a whole number"));

  // A crash while writing leaves a partial .tmp beside the good checkpoint: it is ignored.
  write_file(out / "checkpoint.bin.tmp", good.substr(0, 100));
  r = grainflow(dir, resume_args(out, 1));
  INFO(r.err);
  CHECK(r.code == 0);
  CHECK(json::parse(read_file(out / "summary.json")).at("complete") == true);
  CHECK_FALSE(fs::exists(file));

  // A fresh run into a folder with a checkpoint never resumed keeps that one aside.
  REQUIRE(grainflow(dir, run_args(case_path, out, 1) + " --stop-after-steps 500").code == 3);
  const std::string earlier = read_file(file);
  r = grainflow(dir, run_args(case_path, out, 1) + " --stop-after-steps 1000");
  CHECK(r.code == 3);
  CHECK_THAT(r.err, Catch::Contains("checkpoint.bin.earlier"));
  const bool kept = read_file(out / "checkpoint.bin.earlier") == earlier;
  CHECK(kept);
  fs::remove_all(dir);
}

TEST_CASE("checkpoint: a world state saved and loaded steps on bit for bit", "[checkpoint]") {
  const OneThread one_thread;
  const fs::path dir = work_dir("world");
  const fs::path case_path = write_case(dir);
  const CaseDef def = parse_case_text(read_file(case_path), case_path.string());
  SiloLayout layout;
  World world = build_case_world(def, &layout);
  SiloScenario scenario(world, def, layout);
  while (world.progress.step_count < 6000)
    scenario.advance(1000);
  REQUIRE(world.bodies.size() > 20);
  const fs::path state = dir / "world.state";
  save_world_state(state.string(), world, case_path.string());
  World loaded = load_world_state(state.string(), case_path.string());
  CHECK(loaded.progress.step_count == world.progress.step_count);
  CHECK(loaded.bodies.x == world.bodies.x);
  CHECK(loaded.pairs.shear == world.pairs.shear);
  CHECK(loaded.materials.pairs[0].friction == world.materials.pairs[0].friction);
  for (int k = 0; k < 5; ++k) {
    advance(world, 300);
    advance(loaded, 300);
  }
  CHECK(loaded.progress.rebuild_count == world.progress.rebuild_count);
  CHECK(loaded.bodies.x == world.bodies.x);  // exact: vector equality compares the doubles
  CHECK(loaded.bodies.y == world.bodies.y);
  CHECK(loaded.bodies.omega == world.bodies.omega);
  CHECK(loaded.pairs.shear == world.pairs.shear);
  CHECK(loaded.pairs.wall_shear == world.pairs.wall_shear);

  // A changed case file is refused.
  write_file(case_path, read_file(case_path) + "\n");
  CHECK_THROWS_WITH(load_world_state(state.string(), case_path.string()),
                    Catch::Contains("the case file changed since the checkpoint was written"));
  fs::remove_all(dir);
}

// At every chunk boundary of a whole run of the case, the run is checkpointed and restored into
// a freshly built world and scenario; both advance one chunk and their complete serialized
// states must be the same bytes. State the checkpoint missed would show up here, including the
// states that only some boundaries have (bodies just removed, a phase just begun).
struct BoundaryCounts {
  std::size_t boundaries = 0, just_removed = 0, phases_seen = 0;
  // Chunks in which the restored world rebuilt the fast pairs alone (broadphase/fast_pairs.h):
  // its first such rebuild makes every per-body list afresh, where the original's moves them.
  std::size_t fast_rebuilds_after_restore = 0;
};
BoundaryCounts check_every_chunk_boundary(const fs::path& dir, const fs::path& case_path,
                                          std::uint64_t chunk_steps = 200) {
  const std::string text = read_file(case_path);
  const CaseDef def = parse_case_text(text, case_path.string());
  const CaseIdentity id{case_path.string(), fnv1a64(text)};
  SiloLayout layout;
  World world = build_case_world(def, &layout);
  SiloScenario scenario(world, def, layout);
  RunDriverState driver;
  driver.snapshot_times = {0.0, 0.5};
  driver.next_speed_picture = 2;
  const std::string a = (dir / "a.bin").string(), b = (dir / "b.bin").string();
  BoundaryCounts counts;
  Phase last_phase = scenario.phase();
  while (scenario.phase() != Phase::done) {
    write_run_checkpoint(a, id, world, scenario, driver);
    SiloLayout copy_layout;
    World copy = build_case_world(def, &copy_layout);
    SiloScenario copy_scenario(copy, def, copy_layout);
    RunDriverState copy_driver;
    restore_run_checkpoint(read_checkpoint(a), copy, copy_scenario, copy_driver);
    ++counts.boundaries;
    if (world.list_state.pairs_refresh_needed) ++counts.just_removed;
    INFO("boundary " << counts.boundaries << ", step " << world.progress.step_count << ", "
                     << phase_name(scenario.phase()));
    const Event e = scenario.advance(chunk_steps);
    REQUIRE(copy_scenario.advance(chunk_steps) == e);
    if (copy.stats.fast_rebuild_count > 0) ++counts.fast_rebuilds_after_restore;
    write_run_checkpoint(a, id, world, scenario, driver);
    write_run_checkpoint(b, id, copy, copy_scenario, copy_driver);
    const bool same_state = read_file(a) == read_file(b);
    REQUIRE(same_state);
    if (scenario.phase() != last_phase) ++counts.phases_seen;
    last_phase = scenario.phase();
  }
  return counts;
}

TEST_CASE(
    "checkpoint: restored at every chunk boundary, the state steps on exactly as the original's",
    "[checkpoint]") {
  // Both bitwise force strategies: they keep different parts of the pair list up to date.
  const std::string strategy = GENERATE(as<std::string>{}, "gather", "colored");
  INFO("force strategy " << strategy);
  const OneThread one_thread;
  const fs::path dir = work_dir("every_chunk_" + strategy);
  fs::path case_path = write_case(dir);
  {
    json c = json::parse(read_file(case_path));
    c["integration"]["force_strategy"] = strategy;
    write_file(case_path, c.dump(2));
  }
  const BoundaryCounts counts = check_every_chunk_boundary(dir, case_path);
  CHECK(counts.phases_seen == 3);  // settle, discharge, done
  CHECK(counts.boundaries > 30);   // many chunks of 200 steps (44-45 at the 0.5 x critical default)
  CHECK(counts.just_removed > 0);  // boundaries right after bodies left through the outlet
  fs::remove_all(dir);
}

TEST_CASE(
    "checkpoint: a multi-rate clump-and-dust run restored at every chunk boundary steps on "
    "exactly",
    "[checkpoint]") {
  // The fast class's state between steps (the bodies' travel margins, the class's speeds and
  // halo excess) decides when the list is rebuilt: a margin the checkpoint missed would change
  // a rebuild's step and show up in the bytes, and so would the inner level's members chosen by
  // speed at a list build (saved: re-derived from the speeds at the restore they would differ).
  // The small_clump case reduced to a silo 60 mm wide, in chunks of 50 steps: with 80 bodies
  // (the sanitizer build's), 200-step chunks would end right after a removal at no boundary.
  const OneThread one_thread;
  const fs::path dir = work_dir("every_chunk_multirate");
  json c = json::parse(read_file(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_clump.json"));
  c["generation"][0]["count"] = sanitized() ? 60 : 150;
  c["generation"][1]["count"] = sanitized() ? 20 : 40;
  c["silo"]["half_width"] = "30 mm";
  c["silo"]["cylinder_height"] = "100 mm";
  c["silo"]["extra_wall_height"] = "60 mm";
  c["silo"]["outlet_width"] = "30 mm";
  c["stages"]["fill"]["inlet_width"] = "30 mm";
  c["stages"]["fill"]["inlet_height"] = "30 mm";
  c["output"]["circles"] = json::parse(R"([{"centre": [0, 0.03], "radius": 0.015}])");
  const fs::path case_path = dir / "case.json";
  write_file(case_path, c.dump(2));
  {
    SiloLayout layout;
    const World probe = build_case_world(parse_case_text(c.dump(2), case_path.string()), &layout);
    REQUIRE(probe.rates.config.active);
    REQUIRE(probe.rates.config.inner_substeps > 1);
  }
  const BoundaryCounts counts = check_every_chunk_boundary(dir, case_path, 50);
  CHECK(counts.phases_seen == 3);
  CHECK(counts.boundaries > 80);
  CHECK(counts.just_removed > 0);
  INFO(counts.fast_rebuilds_after_restore << " of " << counts.boundaries << " chunks");
  CHECK(counts.fast_rebuilds_after_restore > 0);
  fs::remove_all(dir);
}
