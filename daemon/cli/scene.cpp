// overstep scene: random scene files (unseen terrain for the benchmarks).
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>

#include "command.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/sim/scene_random.hpp"

namespace {

void usage(FILE* out) {
  std::fprintf(out,
               "usage: overstep scene --random --seed N [--difficulty easy|medium|hard] [--out FILE.yaml]\n"
               "                      [--boxes N] [--bars N] [--cylinders N] [--balls N] [--platforms N]\n"
               "                      [--stairs N] [--gaps N] [--turns N]\n"
               "  Writes a random scene file (config/scenes/README.md format) to FILE.yaml (default: stdout).\n"
               "  A route from the start through --turns corners to a reachable goal carries what a foot can\n"
               "  cross (bars, platforms, gaps between platforms, stairs up and down); clutter (boxes,\n"
               "  cylinders, balls) stands beside it and away from the start and the goal. The same seed and\n"
               "  options give the same file. Counts default to the difficulty's (medium).\n");
}

bool parseCount(const char* s, long long max, long long& v) {
  if (!s || !*s || *s == '-') return false;
  char* end = nullptr;
  v = std::strtoll(s, &end, 10);
  return end && *end == '\0' && v <= max;
}

int runScene(int argc, char** argv) {
  overstep::sim::RandomSceneOptions opt;
  bool random = false, have_seed = false;
  std::string out;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    auto count = [&](int& dst) {
      long long v = 0;
      const char* s = value();
      if (!parseCount(s, 50, v)) {
        std::fprintf(stderr, "overstep scene: %s needs a count 0..50 (got '%s')\n", a.c_str(), s ? s : "");
        return false;
      }
      dst = static_cast<int>(v);
      return true;
    };
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--random") {
      random = true;
    } else if (a == "--seed") {
      long long v = 0;
      const char* s = value();
      if (!parseCount(s, (1LL << 62), v)) {
        std::fprintf(stderr, "overstep scene: --seed needs a non-negative integer (got '%s')\n", s ? s : "");
        return 2;
      }
      opt.seed = static_cast<std::uint64_t>(v);
      have_seed = true;
    } else if (a == "--difficulty") {
      const char* s = value();
      try {
        opt.difficulty = overstep::sim::parseSceneDifficulty(s ? s : "");
      } catch (const std::exception& e) {
        std::fprintf(stderr, "overstep scene: --difficulty: %s\n", e.what());
        return 2;
      }
    } else if (a == "--out") {
      const char* s = value();
      if (!s) { std::fprintf(stderr, "overstep scene: --out needs a file\n"); return 2; }
      out = s;
    } else if (a == "--boxes") { if (!count(opt.boxes)) return 2;
    } else if (a == "--bars") { if (!count(opt.bars)) return 2;
    } else if (a == "--cylinders") { if (!count(opt.cylinders)) return 2;
    } else if (a == "--balls") { if (!count(opt.balls)) return 2;
    } else if (a == "--platforms") { if (!count(opt.platforms)) return 2;
    } else if (a == "--stairs") { if (!count(opt.stairs)) return 2;
    } else if (a == "--gaps") { if (!count(opt.gaps)) return 2;
    } else if (a == "--turns") { if (!count(opt.turns)) return 2;
    } else {
      std::fprintf(stderr, "overstep scene: unknown option '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  if (!random || !have_seed) {
    std::fprintf(stderr, "overstep scene: --random and --seed N are required\n");
    usage(stderr);
    return 2;
  }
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
