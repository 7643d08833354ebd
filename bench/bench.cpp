#include "bench/bench.h"

#include <cstdio>

namespace gf {

int bench_main(const std::vector<std::string>&) {
  std::fprintf(stderr, "grainflow bench: not built yet\n");
  return 1;
}

}  // namespace gf
