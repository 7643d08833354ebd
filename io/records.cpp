#include "io/records.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace gf {

void write_records_json(const std::string& path, const std::vector<Record>& records) {
  nlohmann::json all = nlohmann::json::array();
  for (const Record& record : records) {
    nlohmann::json object = nlohmann::json::object();
    for (const auto& [name, value] : record) {
      nlohmann::json* node = &object;
      std::size_t begin = 0;
      for (std::size_t dot; (dot = name.find('.', begin)) != std::string::npos; begin = dot + 1)
        node = &(*node)[name.substr(begin, dot - begin)];
      std::visit([&](const auto& v) { (*node)[name.substr(begin)] = v; }, value);
    }
    all.push_back(std::move(object));
  }
  std::ofstream out(path);
  out << all.dump(2) << "\n";
  if (!out) throw std::runtime_error("cannot write " + path);
}

}  // namespace gf
