// The `overstep` command line: every command parses its arguments with CLI11 — generated --help
// (exit 0), a clear error and exit code 2 for bad arguments.
#include <gtest/gtest.h>

#include <string>

#include "daemon_process.hpp"
#include "support/build_paths.hpp"

namespace t = overstep::testing;

namespace {
t::RunResult runCli(std::vector<std::string> args) { return t::run(t::binary("overstep"), args); }
}  // namespace

TEST(Cli, HelpIsGeneratedForEveryCommand) {
  for (const char* cmd : {"check-config", "config", "minimal", "model", "perceive", "perception-bench", "plan", "render",
                          "scene", "version", "walk"}) {
    const auto r = runCli({cmd, "--help"});
    EXPECT_EQ(r.code, 0) << cmd << ": " << r.err;
    EXPECT_NE(r.out.find("overstep " + std::string(cmd)), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("-h,--help"), std::string::npos) << r.out;
  }
}

TEST(Cli, BadArgumentsAreClearErrorsWithExitCode2) {
  struct Case {
    std::vector<std::string> args;
    const char* says;
  };
  const Case cases[] = {
      {{"model"}, "--robot is required"},
      {{"model", "--robot"}, "--robot"},
      {{"model", "--robot", "lola", "--bogus"}, "--bogus"},
      {{"plan", "--scene", "x.yaml", "--goal", "1,2"}, "x,y,yaw"},
      {{"plan", "--scene", "x.yaml", "--budget", "-1"}, "--budget"},
      {{"scene", "--random"}, "--seed is required"},
      {{"scene", "--random", "--seed", "1", "--boxes", "99"}, "--boxes"},
      {{"scene", "--random", "--seed", "1", "--difficulty", "extreme"}, "--difficulty"},
      {{"minimal", "--method", "fast"}, "--method"},
      {{"config"}, "At least 1 option"},
      {{"config", "--print-defaults", "nope"}, "unknown kind 'nope'"},
      {{"config", "--check", "robot"}, "needs at least one FILE"},
      {{"check-config"}, "At least 1 option"},
      {{"version", "extra"}, "extra"},
      {{"walk", "--scene", "x.yaml", "--goal", "1,2,z"}, "x,y,yaw"},
      {{"walk"}, "--scene is required"},
      {{"walk", "--scene", "x.yaml", "--planner-budget", "0"}, "--planner-budget"},
  };
  for (const auto& c : cases) {
    const auto r = runCli(c.args);
    std::string cmd;
    for (const auto& a : c.args) cmd += a + " ";
    EXPECT_EQ(r.code, 2) << cmd << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << cmd << "-> " << r.err;
  }
}

TEST(Cli, ConfigPrintsDefaultsAndChecksFiles) {
  auto r = runCli({"config", "--print-defaults", "control"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("feedback:\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("  rca_gain: 0.0\n"), std::string::npos) << r.out;  // the one declared default
  r = runCli({"config", "--list"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("scenario"), std::string::npos);
  t::TempDir dir;
  const auto bad = dir.write("walking.yaml", "timing:\n  t_step_mni: 0.5\n");
  r = runCli({"config", "--check", "walking", bad.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(bad.string() + ":2:3: timing.t_step_mni: unknown key (did you mean 't_step_min'?)"),
            std::string::npos)
      << r.err;
  r = runCli({"config", "--check", "control", std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola/control.yaml"});
  EXPECT_EQ(r.code, 0) << r.err;
}
