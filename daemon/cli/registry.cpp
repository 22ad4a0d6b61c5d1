#include "command.hpp"

#include <algorithm>

namespace overstep::cli {

static std::vector<Command>& registry() {
  static std::vector<Command> r;
  return r;
}

int registerCommand(Command c) {
  auto& r = registry();
  r.push_back(std::move(c));
  std::sort(r.begin(), r.end(), [](const Command& a, const Command& b) { return a.name < b.name; });
  return static_cast<int>(r.size());
}

const std::vector<Command>& commands() { return registry(); }

}  // namespace overstep::cli
