// The run-time data lookup (model/data_path.hpp): explicit path, the caller's base (configuration
// directory or working directory), OVERSTEP_DATA_DIR, <prefix>/share/overstep from the executable.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "overstep/model/data_path.hpp"
#include "support/build_paths.hpp"

namespace fs = std::filesystem;
namespace om = overstep::model;

namespace {

struct TempTree {
  fs::path root = fs::temp_directory_path() / ("overstep_test_data_path_" + std::to_string(::getpid()));
  TempTree() {
    fs::remove_all(root);
    fs::create_directories(root);
  }
  ~TempTree() { fs::remove_all(root); }
  fs::path file(const std::string& rel, const std::string& text = "x\n") const {
    const fs::path p = root / rel;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p;
  }
};

struct EnvGuard {
  EnvGuard() { ::unsetenv("OVERSTEP_DATA_DIR"); }
  ~EnvGuard() { ::unsetenv("OVERSTEP_DATA_DIR"); }
  void set(const std::string& v) { ::setenv("OVERSTEP_DATA_DIR", v.c_str(), 1); }
};

}  // namespace

// The test binary lives in build/tests/: its prefix is the build tree, whose share/overstep has the
// installed layout (links into config/), so the shipped data is found without any compiled-in path.
TEST(DataPath, ExecutableDataDirIsTheBuildTreesShareOverstep) {
  EnvGuard env;
  EXPECT_EQ(om::executablePrefix(), fs::path(OVERSTEP_BINARY_DIR));
  EXPECT_EQ(om::executableDataDir(), fs::path(OVERSTEP_BINARY_DIR) / "share/overstep");
  ASSERT_EQ(om::dataDirs().size(), 1u);
  const fs::path lola = om::findData("robots/lola/robot.yaml", "robot");
  EXPECT_EQ(lola, fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/robots/lola/robot.yaml");
  EXPECT_TRUE(fs::equivalent(lola, fs::path(OVERSTEP_SOURCE_DIR) / "config/robots/lola/robot.yaml"));
  EXPECT_TRUE(om::lookupData("scenes/flat_floor.yaml").found());
  EXPECT_TRUE(om::lookupData("scenarios/minimal.yaml").found());
  EXPECT_TRUE(om::lookupData("overstepd.yaml").found());
}

TEST(DataPath, OrderIsBaseThenEnvironmentThenExecutablePrefix) {
  EnvGuard env;
  TempTree t;
  const fs::path in_base = t.file("conf/scenes/flat_floor.yaml");
  const fs::path in_env1 = t.file("env1/scenes/only_env.yaml");
  const fs::path in_env2 = t.file("env2/scenes/only_env.yaml");
  t.file("env2/scenes/flat_floor.yaml");
  env.set((t.root / "env1").string() + "::" + (t.root / "env2").string() + ":");

  // The configuration's directory wins over the data directories.
  EXPECT_EQ(om::findData("scenes/flat_floor.yaml", "walking.scene:", t.root / "conf"), in_base);
  // Then OVERSTEP_DATA_DIR, left to right (empty entries ignored).
  EXPECT_EQ(om::findData("scenes/only_env.yaml", "walking.scene:", t.root / "conf"), in_env1);
  fs::remove(in_env1);
  EXPECT_EQ(om::findData("scenes/only_env.yaml", "walking.scene:", t.root / "conf"), in_env2);
  // Then the executable's share/overstep (the build tree's here): files the others lack.
  EXPECT_EQ(om::findData("robots/lola/robot.yaml", "robot", t.root / "conf"),
            fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/robots/lola/robot.yaml");

  const om::DataLookup r = om::lookupData("scenes/none.yaml", t.root / "conf");
  EXPECT_FALSE(r.found());
  ASSERT_EQ(r.tried.size(), 4u);
  EXPECT_EQ(r.tried[0], t.root / "conf/scenes/none.yaml");
  EXPECT_EQ(r.tried[1], t.root / "env1/scenes/none.yaml");
  EXPECT_EQ(r.tried[2], t.root / "env2/scenes/none.yaml");
  EXPECT_EQ(r.tried[3], fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/scenes/none.yaml");
}

TEST(DataPath, EmptyBaseIsTheWorkingDirectory) {
  EnvGuard env;
  TempTree t;
  const fs::path f = t.file("scenes/here.yaml");
  const fs::path old = fs::current_path();
  fs::current_path(t.root);
  const om::DataLookup r = om::lookupData("scenes/here.yaml");
  const om::DataLookup up = om::lookupData("scenes/../scenes/here.yaml");
  fs::current_path(old);
  EXPECT_EQ(r.path, f);
  EXPECT_EQ(up.path, f);  // normalised
}

TEST(DataPath, AbsolutePathsAreTakenAsTheyAre) {
  EnvGuard env;
  TempTree t;
  const fs::path f = t.file("robots/x/robot.yaml");
  env.set(t.root.string());
  EXPECT_EQ(om::findData(f, "robot"), f);
  const om::DataLookup r = om::lookupData("/no/such/overstep/file.yaml", t.root);
  EXPECT_FALSE(r.found());
  ASSERT_EQ(r.tried.size(), 1u);  // neither the base nor a data directory
  EXPECT_EQ(r.tried[0], fs::path("/no/such/overstep/file.yaml"));
  EXPECT_FALSE(om::lookupData("").found());
}

TEST(DataPath, NotFoundSaysWhereItLooked) {
  EnvGuard env;
  TempTree t;
  env.set((t.root / "data").string());
  try {
    (void)om::findData("recordings/missing", "perception.source", t.root / "etc");
    FAIL() << "no exception";
  } catch (const om::DataNotFound& e) {
    const std::string msg = e.what();
    const std::string expected = "perception.source 'recordings/missing' not found (looked in " +
                                 (t.root / "etc/recordings/missing").string() + ", " +
                                 (t.root / "data/recordings/missing").string() + ", " +
                                 (fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/recordings/missing").string() + ")";
    EXPECT_EQ(msg, expected);
    EXPECT_EQ(e.tried().size(), 3u);
  }
}

// Directories count (recordings, robots); a path that names nothing does not.
TEST(DataPath, DirectoriesAreFound) {
  EnvGuard env;
  TempTree t;
  t.file("recordings/r1/depth.txt");
  env.set(t.root.string());
  EXPECT_EQ(om::findData("recordings/r1", "perception.source"), t.root / "recordings/r1");
}
