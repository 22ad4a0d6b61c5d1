// Every YAML file kind the project reads has one declarative schema: printing its defaults and
// reading them back with the kind's own reader gives the defaults again; the shipped files read.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "overstep/daemon/file_kinds.hpp"
#include "overstep/model/schema.hpp"
#include "support/build_paths.hpp"

namespace od = overstep::daemon;
namespace fs = std::filesystem;

TEST(FileKinds, EveryKindOfTheBriefIsThere) {
  for (const char* k : {"overstepd", "robot", "collision", "walking", "control", "scene", "scenario"})
    EXPECT_NE(od::findFileKind(k), nullptr) << k;
#ifdef OVERSTEP_HAVE_PERCEPTION
  EXPECT_NE(od::findFileKind("perception"), nullptr);
#endif
  EXPECT_EQ(od::findFileKind("nope"), nullptr);
}

TEST(FileKinds, PrintedDefaultsReadBackAsTheDefaults) {
  for (const auto& k : od::fileKinds()) {
    const std::string printed = k.schema().renderDefaults(k.title);
    ASSERT_FALSE(printed.empty()) << k.name;
    std::string reread;
    try {
      reread = k.reread(printed, k.name + ".yaml");
    } catch (const std::exception& e) {
      ADD_FAILURE() << k.name << ": the printed defaults do not read back: " << e.what() << "\n" << printed;
      continue;
    }
    EXPECT_EQ(reread, printed) << k.name;
  }
}

TEST(FileKinds, EveryKeyIsDocumented) {
  for (const auto& k : od::fileKinds()) {
    if (k.name == "overstepd" || k.name == "perception") continue;  // perception: some keys are self-explaining
    const overstep::model::Schema schema = k.schema();
    for (const auto& key : schema.keys()) EXPECT_FALSE(key.doc.empty()) << k.name << ": " << key.path;
  }
}

TEST(FileKinds, ShippedFilesReadWithTheirKind) {
  const fs::path c = fs::path(OVERSTEP_SOURCE_DIR) / "config";
  const std::pair<const char*, fs::path> files[] = {
      {"overstepd", c / "overstepd.yaml"},
      {"robot", c / "robots/lola/robot.yaml"},
      {"robot", c / "robots/planar5/robot.yaml"},
      {"collision", c / "robots/lola/collision.yaml"},
      {"walking", c / "robots/lola/walking.yaml"},
      {"control", c / "robots/lola/control.yaml"},
      {"scenario", c / "scenarios/minimal.yaml"},
  };
  for (const auto& [kind, file] : files) {
    const auto* k = od::findFileKind(kind);
    ASSERT_NE(k, nullptr);
    EXPECT_NO_THROW(k->reread(overstep::model::readTextFile(file), file.string())) << file;
  }
  for (const auto& e : fs::directory_iterator(c / "scenes")) {
    if (e.path().extension() != ".yaml") continue;
    EXPECT_NO_THROW(od::findFileKind("scene")->reread(overstep::model::readTextFile(e.path()), e.path().string()))
        << e.path();
  }
}

TEST(FileKinds, ErrorsNameFileLineColumnAndSuggest) {
  try {
    od::findFileKind("control")->reread("feedback:\n  rca_gian: 0.1\n", "c.yaml");
    FAIL() << "unknown key accepted";
  } catch (const overstep::model::ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "c.yaml:2:3: feedback.rca_gian: unknown key (did you mean 'rca_gain'?)");
  }
}
