// parse_case for an already parsed JSON document (tests, tools that build cases in code).
// Kept out of io/case.h so that only the files that need nlohmann-json include it.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "core/defs.h"

namespace gf {

// Validates a case document; see io/case.h for the errors. Duplicate keys cannot be detected here
// (nlohmann keeps the last one); parse_case_text and load_case reject them.
CaseDef parse_case(const nlohmann::json& j, const std::string& source_name);

}  // namespace gf
