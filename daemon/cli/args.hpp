#pragma once
// Argument parsing of the `overstep` subcommands: CLI11 (Debian libcli11-dev), with the help text
// generated from the declared options. Shared here: the parse-and-exit-code rule and the option
// types more than one command takes (a goal pose).
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <optional>
#include <string>

namespace overstep::cli {

/// A subcommand's CLI11 app: named "overstep NAME" in help and errors.
struct App : CLI::App {
  App(const std::string& name, const std::string& summary) : CLI::App(summary, "overstep " + name) {
    set_help_flag("-h,--help", "Print this help and exit");
  }
};

/// Parses argv (argv[0] is the subcommand's name) into `app`. Returns nullopt to go on, or the exit
/// code to return: 0 after --help (printed to stdout), 2 for bad arguments (the error and a
/// pointer to --help on stderr).
inline std::optional<int> parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return std::nullopt;
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
}

/// A goal pose "x,y,yaw" (three finite numbers): the one parser of --goal.
struct Goal {
  double x = 0.0, y = 0.0, yaw = 0.0;
};

/// Parses "x,y,yaw"; nullopt unless it is exactly three finite numbers.
inline std::optional<Goal> parseGoal(const std::string& s) {
  double v[3];
  std::size_t pos = 0;
  for (int i = 0; i < 3; ++i) {
    const std::size_t end = s.find(',', pos);
    const std::string tok = s.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    if (tok.empty()) return std::nullopt;
    char* e = nullptr;
    v[i] = std::strtod(tok.c_str(), &e);
    if (!e || *e != '\0' || !std::isfinite(v[i])) return std::nullopt;
    if ((i < 2) == (end == std::string::npos)) return std::nullopt;  // 2 commas, no more
    pos = end + 1;
  }
  return Goal{v[0], v[1], v[2]};
}

/// A CLI11 validator for --goal.
inline CLI::Validator goalValidator() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        return parseGoal(s) ? std::string() : "must be x,y,yaw (three numbers), got '" + s + "'";
      },
      "X,Y,YAW");
}

}  // namespace overstep::cli
