// Physics regression of the shipped fill protocol on the default case (cases/small_ball.json):
// a settled pack must stand on its walls as a Janssen pack does, not on the hopper like a
// liquid. With the inter-particle friction off during the fill, frictionless disks roll on the
// frictional walls, no wall shear builds, and the cylinder walls carry 0.4 % of the weight at
// the opening (bench/RESULTS.md, the fill study).
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/scenario.h"
#include "io/case.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif

namespace {

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("silo physics: the default case's pack stands on its walls at the opening", "[physics]") {
  const std::string text =
      read_text(std::filesystem::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_ball.json");
  // Two fill seeds: one pack could pass by luck. Four seeds of this protocol gave wall shares
  // 0.21-0.28 and K 0.53-0.66 (mobilised friction 0.19-0.23); the bounds leave room for other
  // seeds and for rounding changes, and still fail the literal protocol (0.004 and K 0.9-1.7 of
  // a crystal, with a mobilised friction of 0.002).
  for (const std::uint64_t seed : {1u, 2u}) {
    gf::CaseDef def = gf::parse_case_text(text, "cases/small_ball.json");
    def.fill.seed = seed;
    gf::SiloLayout layout;
    gf::World world = gf::build_case_world(def, &layout);
    gf::SiloScenario scenario(world, def, layout);
    while (scenario.phase() != gf::Phase::discharge && scenario.phase() != gf::Phase::done)
      scenario.advance(1000);
    REQUIRE(scenario.phase() == gf::Phase::discharge);
    const gf::StaticState& st = scenario.results().static_state;
    const gf::WallLoad& load = st.wall_load;
    const double mu = load.shear_to_normal();
    const gf::JanssenFit fit = gf::fit_static_janssen(gf::static_profile(st, layout), st, layout,
                                                      world.settings.gravity.y(), mu);
    INFO("seed " << seed << ": cylinder share " << load.cylinder_share() << ", hopper "
                 << load.hopper_share() << ", outlet plate " << load.outlet_share()
                 << ", mobilised friction " << load.mobilised_friction() << ", tau/p " << mu
                 << ", K " << fit.lateral_ratio);
    // The three shares are the whole weight, as the pack is at rest (settle criteria: rms speed
    // below 0.01 m/s): within 2 %, the residual accelerations and the pebbles just below the
    // outlet plate's line counted as out of the silo.
    CHECK(load.cylinder_share() + load.hopper_share() + load.outlet_share() ==
          Approx(1.0).margin(0.02));
    CHECK(load.cylinder_share() >= 0.15);
    REQUIRE(fit.valid);
    CHECK(fit.lateral_ratio >= 0.3);
    CHECK(fit.lateral_ratio <= 1.2);
  }
}
