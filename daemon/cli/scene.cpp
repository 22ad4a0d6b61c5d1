// overstep scene: random scene files (unseen terrain for the benchmarks).
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>

#include "args.hpp"
#include "command.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/sim/scene_random.hpp"

namespace {

int runScene(int argc, char** argv) {
  overstep::sim::RandomSceneOptions opt;
  std::string out, difficulty = "medium";
  overstep::cli::App app(
      "scene",
      "Writes a random scene file (config/scenes/README.md format) to FILE.yaml (default: stdout).\n"
      "A route from the start through --turns corners to a reachable goal carries what a foot can\n"
      "cross (bars, platforms, gaps between platforms, stairs up and down); clutter (boxes,\n"
      "cylinders, balls) stands beside it and away from the start and the goal. The same seed and\n"
      "options give the same file. Counts default to the difficulty's.");
  bool random = false;
  app.add_flag("--random", random, "Generate a random scene (required)")->required();
  app.add_option("--seed", opt.seed, "Seed of the generator")->required()->check(CLI::Range(std::uint64_t{0}, std::uint64_t{1} << 62));
  app.add_option("--difficulty", difficulty, "easy, medium or hard")->check(CLI::IsMember({"easy", "medium", "hard"}))->capture_default_str();
  app.add_option("--out", out, "Output file (default: stdout)")->type_name("FILE.yaml");
  for (auto [name, field] : {std::pair<const char*, int*>{"--boxes", &opt.boxes}, {"--bars", &opt.bars},
                             {"--cylinders", &opt.cylinders}, {"--balls", &opt.balls}, {"--platforms", &opt.platforms},
                             {"--stairs", &opt.stairs}, {"--gaps", &opt.gaps}, {"--turns", &opt.turns}})
    app.add_option(name, *field, "Count 0..50")->check(CLI::Range(0, 50))->type_name("N");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  opt.difficulty = overstep::sim::parseSceneDifficulty(difficulty);
  std::string text;
  try {
    text = overstep::sim::generateRandomScene(opt);
    overstep::sim::parseScene(text, "generated");  // the generator's output always loads
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep scene: %s\n", e.what());
    return 1;
  }
  if (out.empty()) {
    std::fputs(text.c_str(), stdout);
    return 0;
  }
  std::ofstream f(out, std::ios::binary);
  f << text;
  f.close();
  if (!f) {
    std::fprintf(stderr, "overstep scene: cannot write %s\n", out.c_str());
    return 1;
  }
  std::fprintf(stderr, "overstep scene: wrote %s\n", out.c_str());
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("scene", "write a random scene file (--random --seed N [--difficulty ...])", runScene);
