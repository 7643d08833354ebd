// The benchmark harness (`grainflow bench`).
#pragma once

#include <string>
#include <vector>

namespace gf {

int bench_main(const std::vector<std::string>& args);

}  // namespace gf
