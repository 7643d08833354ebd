// Results as JSON records, for the tools that report something other than a run's summary.json
// (grainflow bench --json). A record is a list of named values; a name with dots ("a.b") nests
// the value in objects. The writer is io/'s: the engine and the benchmark hold no JSON.
#pragma once

#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace gf {

using RecordValue = std::variant<double, std::string, std::vector<double>>;
using Record = std::vector<std::pair<std::string, RecordValue>>;

// Writes the records as a JSON array of objects to path; throws std::runtime_error if the file
// cannot be written.
void write_records_json(const std::string& path, const std::vector<Record>& records);

}  // namespace gf
