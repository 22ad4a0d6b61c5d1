#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/daemon_schema.hpp"
#include "overstep/daemon/schema.hpp"
#include "overstep/web/http_server.hpp"
#include "support/build_paths.hpp"

using namespace overstep::daemon;
namespace fs = std::filesystem;

namespace {

const Schema& schema() {
  static const Schema s = overstepdSchema();
  return s;
}

// Parses text that must be rejected and returns its diagnostics.
std::vector<Diagnostic> errorsOf(const std::string& yaml, const Schema& s = schema()) {
  try {
    (void)parseConfig(s, yaml, "test.yaml");
  } catch (const ConfigError& e) {
    return e.diagnostics();
  }
  ADD_FAILURE() << "accepted:\n" << yaml;
  return {};
}

// Exactly one diagnostic, at line:col, for key.
Diagnostic single(const std::string& yaml, int line, int col, const std::string& key) {
  const auto d = errorsOf(yaml);
  EXPECT_EQ(d.size(), 1u) << yaml;
  if (d.empty()) return {};
  EXPECT_EQ(d[0].where.file, "test.yaml");
  EXPECT_EQ(d[0].where.line, line) << d[0].str();
  EXPECT_EQ(d[0].where.column, col) << d[0].str();
  EXPECT_EQ(d[0].key, key) << d[0].str();
  return d[0];
}

}  // namespace

TEST(Config, ShippedConfigurationIsValid) {
  const fs::path file = fs::path(OVERSTEP_SOURCE_DIR) / "config/overstepd.yaml";
  const Config c = loadConfig(schema(), file);
  EXPECT_EQ(c.getString("http.address"), "127.0.0.1");
  EXPECT_EQ(c.getInt("http.port"), 8080);
  EXPECT_EQ(c.getInt("http.limits.header_bytes"), 16384);
  EXPECT_EQ(c.getString("log.level"), "info");
  EXPECT_TRUE(c.isSet("http.port"));
  EXPECT_EQ(c.entry("http.port").where.line, 14);
  EXPECT_EQ(c.file(), file);
}

TEST(Config, ValidFileAcceptedWithTypedValues) {
  const Config c = parseConfig(schema(),
                               "log:\n  level: debug\nhttp:\n  address: \"::1\"\n  port: 9000\n"
                               "  limits:\n    idle_timeout: 2\nrealtime:\n  mlockall: no\n",
                               "test.yaml");
  EXPECT_EQ(c.getString("log.level"), "debug");
  EXPECT_EQ(c.getString("http.address"), "::1");
  EXPECT_EQ(c.getInt("http.port"), 9000);
  EXPECT_DOUBLE_EQ(c.getDouble("http.limits.idle_timeout"), 2.0);  // an integer is a number
  EXPECT_FALSE(c.getBool("realtime.mlockall"));
  EXPECT_FALSE(c.isSet("http.limits.header_bytes"));
  EXPECT_EQ(c.getInt("http.limits.header_bytes"), 16384);
  const auto o = httpOptions(c);
  EXPECT_EQ(o.port, 9000);
  EXPECT_EQ(o.limits.idle_timeout.count(), 2000);
}

TEST(Config, EmptyFileAndEmptySectionsGiveDefaults) {
  const Config a = parseConfig(schema(), "", "test.yaml");
  const Config b = parseConfig(schema(), "http:\nlog:\n", "test.yaml");
  const Config d = Config::defaults(schema());
  EXPECT_TRUE(a.changedKeys(d).empty());
  EXPECT_TRUE(b.changedKeys(d).empty());
  for (const auto& k : schema().keys()) EXPECT_FALSE(a.isSet(k.path)) << k.path;
}

TEST(Config, DocumentedDefaultsAreAValidConfigurationOfTheDefaults) {
  const std::string text = schema().renderDefaults("title");
  const Config c = parseConfig(schema(), text, "defaults.yaml");
  EXPECT_TRUE(c.changedKeys(Config::defaults(schema())).empty());
  for (const auto& k : schema().keys()) {
    EXPECT_TRUE(c.isSet(k.path)) << k.path << " missing from the defaults";
    EXPECT_FALSE(k.doc.empty()) << k.path << " is undocumented";
  }
  EXPECT_NE(text.find("reloadable"), std::string::npos);
}

TEST(Config, WrongTypeNamesFileLineColumnAndKey) {
  auto d = single("http:\n  port: abc\n", 2, 9, "http.port");
  EXPECT_NE(d.message.find("expected an integer"), std::string::npos) << d.str();
  EXPECT_EQ(d.str(), "test.yaml:2:9: error: key 'http.port': expected an integer, got 'abc'");
  d = single("http:\n  port: 80.5\n", 2, 9, "http.port");
  d = single("http:\n  port: \"8080\"\n", 2, 9, "http.port");  // a string is not an integer
  EXPECT_NE(d.message.find("quoted"), std::string::npos) << d.str();
  d = single("http:\n  port: [1, 2]\n", 2, 9, "http.port");
  d = single("realtime:\n  mlockall: maybe\n", 2, 13, "realtime.mlockall");
  d = single("http:\n  limits:\n    idle_timeout: fast\n", 3, 19, "http.limits.idle_timeout");
  d = single("http:\n  address: {a: 1}\n", 2, 12, "http.address");
  d = single("http: 5\n", 1, 7, "http");
  EXPECT_NE(d.message.find("mapping"), std::string::npos);
}

TEST(Config, MissingValueIsReportedAtItsKey) {
  const auto d = single("http:\n  port:\n", 2, 3, "http.port");
  EXPECT_NE(d.message.find("null"), std::string::npos) << d.str();
}

TEST(Config, OutOfRangeNamesTheRange) {
  auto d = single("http:\n  port: 70000\n", 2, 9, "http.port");
  EXPECT_EQ(d.str(), "test.yaml:2:9: error: key 'http.port': 70000 is out of range [1, 65535]");
  d = single("http:\n  port: 0\n", 2, 9, "http.port");
  d = single("http:\n  limits:\n    idle_timeout: 0.0\n", 3, 19, "http.limits.idle_timeout");
  EXPECT_NE(d.message.find("out of range [0.05, 3600]"), std::string::npos) << d.str();
  d = single("realtime:\n  control_priority: 100\n", 2, 21, "realtime.control_priority");
  d = single("http:\n  limits:\n    idle_timeout: .nan\n", 3, 19, "http.limits.idle_timeout");
}

TEST(Config, UnknownKeysSuggestTheNearestValidKey) {
  auto d = single("http:\n  prot: 8080\n", 2, 3, "http.prot");
  EXPECT_EQ(d.suggestion, "http.port");
  EXPECT_EQ(d.str(), "test.yaml:2:3: error: key 'http.prot': unknown key (did you mean 'http.port'?)");
  d = single("htpp:\n  port: 1\n", 1, 1, "htpp");
  EXPECT_EQ(d.suggestion, "http");
  d = single("port: 1\n", 1, 1, "port");  // right name, wrong section
  EXPECT_EQ(d.suggestion, "http.port");
  d = single("http:\n  limits:\n    header_byte: 1\n", 3, 5, "http.limits.header_byte");
  EXPECT_EQ(d.suggestion, "http.limits.header_bytes");
  d = single("log:\n  levle: info\n", 2, 3, "log.levle");
  EXPECT_EQ(d.suggestion, "log.level");
  d = single("zebra_crossing: 1\n", 1, 1, "zebra_crossing");
  EXPECT_EQ(d.suggestion, "");  // nothing close: no suggestion
  EXPECT_EQ(d.str().find("did you mean"), std::string::npos);
}

TEST(Config, BadChoiceSuggestsTheNearestChoice) {
  const auto d = single("log:\n  level: infoo\n", 2, 10, "log.level");
  EXPECT_EQ(d.suggestion, "info");
  EXPECT_NE(d.message.find("trace, debug, info"), std::string::npos) << d.str();
}

TEST(Config, ValidatorRejectsAHostName) {
  const auto d = single("http:\n  address: localhost\n", 2, 12, "http.address");
  EXPECT_NE(d.message.find("numeric"), std::string::npos);
}

TEST(Config, DuplicateKeysAreErrors) {
  const auto d = single("log:\n  level: info\n  level: debug\n", 3, 3, "log.level");
  EXPECT_NE(d.message.find("duplicate"), std::string::npos);
}

TEST(Config, SyntaxErrorsHaveAPosition) {
  const auto d = errorsOf("http:\n  port: [1, 2\n");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_GT(d[0].where.line, 0);
  EXPECT_NE(d[0].message.find("YAML syntax error"), std::string::npos);
  const auto d2 = errorsOf("- a\n- b\n");
  ASSERT_EQ(d2.size(), 1u);
  EXPECT_NE(d2[0].message.find("mapping"), std::string::npos);
}

TEST(Config, EveryProblemOfAFileIsReportedAtOnce) {
  const auto d = errorsOf("http:\n  port: -1\n  prot: 1\nlog:\n  level: loud\nzzz: 1\n");
  ASSERT_EQ(d.size(), 4u);
  EXPECT_EQ(d[0].key, "http.port");
  EXPECT_EQ(d[1].key, "http.prot");
  EXPECT_EQ(d[2].key, "log.level");
  EXPECT_EQ(d[3].key, "zzz");
  try {
    (void)parseConfig(schema(), "http:\n  port: -1\n  prot: 1\n", "x.yaml");
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("x.yaml:2:9"), std::string::npos) << what;
    EXPECT_NE(what.find("x.yaml:3:3"), std::string::npos) << what;
  }
}

TEST(Config, MissingFileIsAConfigError) {
  try {
    (void)loadConfig(schema(), "/nonexistent/overstepd.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/overstepd.yaml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
}

TEST(Config, ListsAndPaths) {
  Schema s;
  s.section("ctrl", "controller");
  s.add(Key::numbers("ctrl.weights", {1.0, 2.0}).range(0, 10).size(2, 3).describe("w"));
  s.add(Key::strings("ctrl.names", {"a"}).describe("n"));
  s.add(Key::file("ctrl.robot", "robots/x/robot.yaml").describe("r"));
  const Config c = parseConfig(s, "ctrl:\n  weights: [0.5, 3, 4]\n  names: [x, y]\n", "/etc/o/a.yaml");
  EXPECT_EQ(c.getDoubles("ctrl.weights"), (std::vector<double>{0.5, 3, 4}));
  EXPECT_EQ(c.getStrings("ctrl.names"), (std::vector<std::string>{"x", "y"}));
  EXPECT_EQ(c.getPath("ctrl.robot"), fs::path("/etc/o/robots/x/robot.yaml"));

  auto d = errorsOf("ctrl:\n  weights: [1, 11]\n", s);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NE(d[0].message.find("element 1"), std::string::npos) << d[0].str();
  d = errorsOf("ctrl:\n  weights: [1]\n", s);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NE(d[0].message.find("expected 2 to 3"), std::string::npos) << d[0].str();
  d = errorsOf("ctrl:\n  weights: [1, x]\n", s);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].where.line, 2);
  EXPECT_EQ(d[0].where.column, 16);
  d = errorsOf("ctrl:\n  robot: \"\"\n", s);
  ASSERT_EQ(d.size(), 1u);
}

TEST(Config, TypedAccessOfTheWrongTypeIsAProgrammingError) {
  const Config c = Config::defaults(schema());
  EXPECT_THROW(c.getString("http.port"), std::logic_error);
  EXPECT_THROW(c.getInt("no.such.key"), std::logic_error);
}

TEST(Config, ReloadAdoptsOnlyReloadableKeys) {
  const Config a = parseConfig(schema(), "http:\n  port: 9000\n", "a.yaml");
  const Config b = parseConfig(schema(), "log:\n  level: debug\nhttp:\n  port: 9001\n", "a.yaml");
  auto changed = a.changedKeys(b);
  std::sort(changed.begin(), changed.end());
  EXPECT_EQ(changed, (std::vector<std::string>{"http.port", "log.level"}));
  const Config r = a.reloadFrom(b);
  EXPECT_EQ(r.getString("log.level"), "debug");  // reloadable
  EXPECT_EQ(r.getInt("http.port"), 9000);         // needs a restart
}

TEST(Schema, RejectsInconsistentDeclarations) {
  Schema s;
  s.section("a", "A");
  s.add(Key::integer("a.x", 1).range(0, 5).describe("x"));
  EXPECT_THROW(s.add(Key::integer("a.x", 1)), std::logic_error);           // twice
  EXPECT_THROW(s.add(Key::integer("b.x", 1)), std::logic_error);           // no section b
  EXPECT_THROW(s.add(Key::integer("a.y", 9).range(0, 5)), std::logic_error);  // bad default
  EXPECT_THROW(s.add(Key::choice("a.c", "z", {"p", "q"})), std::logic_error);
  EXPECT_THROW(s.section("a.x", "clash"), std::logic_error);
  EXPECT_THROW(s.section("c.d", "no parent"), std::logic_error);
  EXPECT_THROW(s.add(Key::integer("a..z", 1)), std::logic_error);
  EXPECT_NO_THROW(s.section("a", ""));  // re-declaring a section is fine
}

TEST(Schema, EditDistance) {
  EXPECT_EQ(editDistance("", ""), 0u);
  EXPECT_EQ(editDistance("port", "port"), 0u);
  EXPECT_EQ(editDistance("prot", "port"), 1u);  // transposition
  EXPECT_EQ(editDistance("kitten", "sitting"), 3u);
  EXPECT_EQ(editDistance("", "abc"), 3u);
}

// A relative configuration path: the working directory, then the installation's etc/overstep,
// then the data directories, which hold the pristine default (build/share/overstep here) -- never
// a compiled-in source tree.
TEST(Config, RelativeConfigPathsResolveThroughTheDataLookup) {
  ::unsetenv("OVERSTEP_DATA_DIR");
  const fs::path p = resolveConfigPath("overstepd.yaml");
  EXPECT_TRUE(fs::equivalent(p, fs::path(OVERSTEP_SOURCE_DIR) / "config/overstepd.yaml")) << p;
  EXPECT_EQ(p, fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/overstepd.yaml");
  EXPECT_EQ(resolveConfigPath("/abs/none.yaml"), fs::path("/abs/none.yaml"));
  EXPECT_EQ(resolveConfigPath("no/such/file.yaml"), fs::path("no/such/file.yaml"));
  const auto r = lookupConfigFile("no/such/file.yaml");
  EXPECT_FALSE(r.found());
  ASSERT_EQ(r.tried.size(), 3u);  // working directory, build/etc/overstep, build/share/overstep
  EXPECT_EQ(r.tried[0], fs::current_path() / "no/such/file.yaml");
  EXPECT_EQ(r.tried[1], fs::path(OVERSTEP_BINARY_DIR) / "etc/overstep/no/such/file.yaml");
  EXPECT_EQ(r.tried[2], fs::path(OVERSTEP_BINARY_DIR) / "share/overstep/no/such/file.yaml");
  EXPECT_EQ(installedConfigDir(), fs::path(OVERSTEP_BINARY_DIR) / "etc/overstep");
  // The working directory comes first.
  const fs::path old = fs::current_path();
  const fs::path tmp = fs::temp_directory_path() / ("overstep_cfg_lookup_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  { std::ofstream(tmp / "overstepd.yaml") << "log:\n  level: info\n"; }
  fs::current_path(tmp);
  EXPECT_EQ(resolveConfigPath("overstepd.yaml"), tmp / "overstepd.yaml");
  fs::current_path(old);
  fs::remove_all(tmp);
}

// walking.hardware selects the backend with its settings (documented defaults).
TEST(Config, HardwareBackendIsSelectable) {
  const Config d = parseConfig(schema(), "", "test.yaml");
  EXPECT_EQ(d.getString("walking.hardware.backend"), "sim");
  EXPECT_EQ(d.getInt("walking.hardware.robot_port"), 50100);
  EXPECT_EQ(d.getInt("walking.hardware.local_port"), 50101);
  EXPECT_DOUBLE_EQ(d.getDouble("walking.hardware.watchdog_timeout"), 0.02);
  const Config c = parseConfig(schema(),
                               "walking:\n  hardware:\n    backend: udp\n    robot_address: 10.0.0.7\n"
                               "    robot_port: 7000\n    local_port: 0\n    watchdog_timeout: 0.05\n",
                               "test.yaml");
  EXPECT_EQ(c.getString("walking.hardware.backend"), "udp");
  EXPECT_EQ(c.getString("walking.hardware.robot_address"), "10.0.0.7");
  EXPECT_EQ(c.getInt("walking.hardware.robot_port"), 7000);
  EXPECT_EQ(c.getInt("walking.hardware.local_port"), 0);
  const auto bad = single("walking:\n  hardware:\n    backend: usb\n", 3, 14, "walking.hardware.backend");
  EXPECT_NE(bad.message.find("sim, udp"), std::string::npos) << bad.str();
  const auto host = single("walking:\n  hardware:\n    robot_address: lola.local\n", 3, 20,
                           "walking.hardware.robot_address");
  EXPECT_NE(host.message.find("IPv4"), std::string::npos) << host.str();
}
