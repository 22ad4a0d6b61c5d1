#include <gtest/gtest.h>

#include "overstep/model/text.hpp"

using overstep::model::editDistance;
using overstep::model::nearestName;

TEST(Text, EditDistanceCountsTranspositionsAsOneEdit) {
  EXPECT_EQ(editDistance("", ""), 0u);
  EXPECT_EQ(editDistance("port", "port"), 0u);
  EXPECT_EQ(editDistance("prot", "port"), 1u);
  EXPECT_EQ(editDistance("kitten", "sitting"), 3u);
  EXPECT_EQ(editDistance("", "abc"), 3u);
  EXPECT_EQ(editDistance("abc", ""), 3u);
}

TEST(Text, NearestNameSuggestsOnlyCloseCandidates) {
  const std::vector<std::string> keys = {"radius", "points", "type"};
  EXPECT_EQ(nearestName("raduis", keys), "radius");
  EXPECT_EQ(nearestName("tpye", keys), "type");
  EXPECT_EQ(nearestName("completely_different", keys), "");
  EXPECT_EQ(nearestName("x", {}), "");
}
