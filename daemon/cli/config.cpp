// overstep config — the documented defaults of every YAML file kind, and checking files of a kind.
#include <iostream>

#include "args.hpp"
#include "command.hpp"
#include "overstep/daemon/file_kinds.hpp"
#include "overstep/model/schema.hpp"

namespace {

std::string kindList() {
  std::string s;
  for (const auto& k : overstep::daemon::fileKinds()) s += (s.empty() ? "" : ", ") + k.name;
  return s;
}

int runConfig(int argc, char** argv) {
  using overstep::daemon::findFileKind;
  overstep::cli::App app(
      "config", "The YAML file kinds the project reads: their keys with type, range, unit, default and doc.\n"
                "Kinds: " + kindList());
  std::string print_kind, check_kind;
  std::vector<std::string> files;
  bool list = false;
  auto* print = app.add_option("--print-defaults", print_kind, "Print every key of KIND with its default and doc, as YAML")
                    ->type_name("KIND");
  auto* check = app.add_option("--check", check_kind, "Read each FILE as a file of KIND with its reader")->type_name("KIND");
  app.add_option("files", files, "Files for --check")->type_name("FILE");
  auto* lst = app.add_flag("--list", list, "List the kinds");
  print->excludes(check)->excludes(lst);
  check->excludes(lst);
  const auto kind_ok = CLI::Validator(
      [](std::string& k) { return findFileKind(k) ? std::string() : "unknown kind '" + k + "' (kinds: " + kindList() + ")"; },
      "KIND");
  print->check(kind_ok);
  check->check(kind_ok);
  app.require_option();  // at least one
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;

  if (list) {
    for (const auto& k : overstep::daemon::fileKinds()) std::cout << k.name << "\t" << k.title << "\n";
    return 0;
  }
  if (!print_kind.empty()) {
    if (!files.empty()) {
      std::cerr << "overstep config: --print-defaults takes no files\n";
      return 2;
    }
    const auto* k = findFileKind(print_kind);
    try {
      std::cout << k->schema().renderDefaults(k->title);
    } catch (const std::exception& e) {  // a schema that contradicts itself: a bug, said clearly
      std::cerr << "overstep config: " << e.what() << "\n";
      return 1;
    }
    return 0;
  }
  if (files.empty()) {
    std::cerr << "overstep config: --check " << check_kind << " needs at least one FILE\n";
    return 2;
  }
  const auto* k = findFileKind(check_kind);
  int rc = 0;
  for (const auto& f : files) {
    try {
      k->reread(overstep::model::readTextFile(f, check_kind + " file"), f);
      std::cout << f << ": ok\n";
    } catch (const std::exception& e) {
      std::cerr << e.what() << "\n";
      rc = 2;
    }
  }
  return rc;
}

}  // namespace

OVERSTEP_COMMAND("config", "print the documented defaults of a file kind, check files of a kind", runConfig);
