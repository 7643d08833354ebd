// The keys of a run's summary.json: every key the writer emits, its unit and its meaning.
//
// One table serves three purposes: the "units" block every summary.json carries, the reference
// document cases/summary_schema.md (`grainflow schema` prints it; a test checks the file is its
// output), and the test that every key a run writes is listed here.
//
// A key path joins object keys with '.'; '*' stands for any key of an object whose keys are
// names or numbers (monitor points, templates, stages) and '[]' for every element of an array of
// objects. A list of numbers is one value.
#pragma once

#include <span>
#include <string>
#include <string_view>

namespace gf {

struct SummaryKey {
  std::string_view path;     // e.g. "static.circles[].porosity_2d", "monitor_points.*.static"
  std::string_view unit;     // SI unit, "-" (dimensionless), "count", "text" or "true/false"
  std::string_view meaning;  // one sentence
};

std::span<const SummaryKey> summary_keys();

// True if a concrete path ("monitor_points.3.static", "static.circles[].radius") matches the
// pattern ('*' matches one key, '[]' matches '[]').
bool summary_path_matches(std::string_view pattern, std::string_view path);

// cases/summary_schema.md: the table as a Markdown document.
std::string summary_schema_markdown();

}  // namespace gf
