#include <gtest/gtest.h>

#include <fstream>

#include "overstep/viz/svg.hpp"

namespace svg = overstep::viz::svg;
using overstep::model::Ssv;
using overstep::model::Vec3;

TEST(Svg, DocumentMapsWorldToPixelsWithYUp) {
  svg::SvgDocument doc(0.0, 1.0, 0.0, 1.0, 100.0, 10.0);
  doc.circle({0.0, 1.0}, 0.1, {});
  const std::string s = doc.str();
  // (0, 1) is the top-left corner of the drawing area: pixel (10, 10), radius 10 px.
  EXPECT_NE(s.find("cx=\"10.00\" cy=\"10.00\" r=\"10.00\""), std::string::npos) << s;
  EXPECT_NE(s.find("width=\"120.00\" height=\"120.00\""), std::string::npos);
}

TEST(Svg, SsvProjectionsAndEscaping) {
  svg::SvgDocument doc(-1, 1, -1, 1);
  doc.ssv(Ssv::line(Vec3(0, 0, 0), Vec3(0.5, 0, 0), 0.1), svg::View::Top, {});
  doc.ssv(Ssv::triangle(Vec3(0, 0, 0), Vec3(0.5, 0, 0), Vec3(0, 0.5, 0), 0.05), svg::View::Top, {});
  doc.text({0, 0}, "a<b & \"c\"");
  const std::string s = doc.str();
  EXPECT_NE(s.find("stroke-linecap=\"round\""), std::string::npos);
  EXPECT_NE(s.find("<polygon"), std::string::npos);
  EXPECT_NE(s.find("a&lt;b &amp; &quot;c&quot;"), std::string::npos);
  EXPECT_EQ(svg::project(svg::View::Front, Vec3(1, 2, 3)), Eigen::Vector2d(-2, 3));
  EXPECT_EQ(svg::project(svg::View::Side, Vec3(1, 2, 3)), Eigen::Vector2d(1, 3));
}

TEST(Svg, LinePlotDrawsEverySeriesAndRejectsMismatchedData) {
  svg::LinePlot plot("cost", "t [s]", "L");
  plot.add({"loc", {0, 1, 2}, {3, 2, 1}, "", false});
  plot.add({"com", {0, 1, 2}, {1, 1, 0.5}, "", true});
  plot.hline(2.5, "budget");
  const std::string s = plot.str();
  EXPECT_EQ(std::count(s.begin(), s.end(), '\n') > 10, true);
  EXPECT_NE(s.find(">loc<"), std::string::npos);
  EXPECT_NE(s.find(">com<"), std::string::npos);
  EXPECT_NE(s.find(">budget<"), std::string::npos);
  EXPECT_THROW(plot.add({"bad", {0, 1}, {1}, "", false}), std::invalid_argument);
  EXPECT_THROW(svg::SvgDocument(1, 0, 0, 1), std::invalid_argument);
}

TEST(Svg, SaveCreatesMissingFoldersAndReportsUnwritablePaths) {
  const std::string dir = testing::TempDir() + "svg_test_dir/sub";
  svg::LinePlot plot("p", "x", "y");
  plot.add({"a", {0, 1}, {0, 1}, "", false});
  plot.save(dir + "/plot.svg");
  std::ifstream f(dir + "/plot.svg");
  EXPECT_TRUE(f.good());
  EXPECT_THROW(plot.save("/proc/overstep-no-such/plot.svg"), std::runtime_error);
}
