// Case files: JSON in, validated gf::CaseDef out (cases/README.md documents every key).
//
// Every error is a gf::DefinitionError whose `path` names the key in the case's vocabulary
// ("materials.ball.kn", "templates.grain.pebbles[2]", "walls[3].material") and whose message says
// what is wrong with it; the caller prefixes the file name. A JSON syntax error has the path
// "<line>:<column>" (1-based, columns in characters). This header does not pull in nlohmann-json;
// parse_case(const nlohmann::json&, ...) lives in io/case_json.h.
#pragma once

#include <string>

#include "core/defs.h"

namespace gf {

// Reads and validates a case file. Throws std::runtime_error if the file cannot be read and
// gf::DefinitionError for anything wrong inside it.
CaseDef load_case(const std::string& path);

// The same for JSON text already in memory; `source_name` is the file name (or any label): a case
// without "name" is named after its stem.
CaseDef parse_case_text(const std::string& text, const std::string& source_name);

// A number as a message shows it: the shortest digits that read back to the same double, in
// plain notation, or with an exponent ("-3.2e5", "1e-6") when its magnitude is 1e5 or more or
// below 1e-4.
std::string short_number(double x);

}  // namespace gf
