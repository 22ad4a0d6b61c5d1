#pragma once
// Small text helpers shared by every configuration parser ("did you mean …?" suggestions).
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace overstep::model {

/// Edit distance (optimal string alignment: insertions, deletions, substitutions and adjacent
/// transpositions each cost 1), so "prot" is 1 away from "port".
std::size_t editDistance(std::string_view a, std::string_view b);

/// The candidate nearest to `key` by editDistance, or "" when none is within `max_distance`
/// (default: a third of the key's length, at least 1 and at most 3).
std::string nearestName(std::string_view key, const std::vector<std::string>& candidates,
                        std::size_t max_distance = 0);

}  // namespace overstep::model
