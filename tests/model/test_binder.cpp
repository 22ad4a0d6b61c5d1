// The declarative schema's binder: one declaration reads a file into a struct and documents it;
// the struct's initialisers are the defaults; errors name file:line:col and the key path.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "overstep/model/binder.hpp"

namespace om = overstep::model;

namespace {

struct Item {
  std::string name;
  double weight = 1.0;
};

struct Sample {
  double gain = 0.5;
  int count = 3;
  bool on = true;
  std::string mode = "fast";
  std::vector<double> limits{1.0, 2.0};
  std::vector<std::vector<double>> points;
  std::vector<Item> items;
  std::vector<std::pair<std::string, double>> pose;
  struct {
    double width = 0.1;
  } foot;
};

void describe(om::Binder& b, Sample& s) {
  b.number("gain", s.gain).range(0, 10).inUnit("1/s").describe("A gain.");
  b.integer("count", s.count).range(1, 9).describe("A count.");
  b.boolean("on", s.on).describe("A switch.");
  b.choice("mode", s.mode, {"fast", "slow"}).describe("A mode.");
  b.numbers("limits", s.limits).size(2, 2).describe("Two limits.");
  b.rows("points", s.points).size(3, 3).describe("Points.");
  b.section("foot", "The foot.", [&](om::Binder& f) { f.number("width", s.foot.width).atLeast(0).describe("Width."); });
  b.list<Item>("items", "Items.", s.items, [](om::Binder& i, Item& e) {
    i.string("name", e.name).required().describe("Name.");
    i.number("weight", e.weight).atLeast(0).describe("Weight.");
  });
  b.numberMap("pose", "Joint values.", s.pose);
}

Sample read(const std::string& yaml) {
  Sample s;
  om::readInto<Sample>(om::loadYaml(yaml, "s.yaml"), "s.yaml", s, describe);
  return s;
}

std::string error(const std::string& yaml) {
  try {
    read(yaml);
  } catch (const om::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST(Binder, DefaultsAreTheStructsInitialisers) {
  const om::Schema s = om::schemaOf<Sample>(describe);
  ASSERT_NE(s.findKey("gain"), nullptr);
  EXPECT_EQ(std::get<double>(s.findKey("gain")->default_value), 0.5);
  EXPECT_EQ(std::get<std::int64_t>(s.findKey("count")->default_value), 3);
  EXPECT_EQ(std::get<double>(s.findKey("foot.width")->default_value), 0.1);
  EXPECT_EQ(s.findKey("gain")->unit, "1/s");
  EXPECT_EQ(s.findSection("items")->kind, om::Section::Kind::List);
  EXPECT_TRUE(s.findKey("items.name")->is_required);
  const Sample d = read("");
  EXPECT_EQ(d.gain, 0.5);
  EXPECT_EQ(d.limits, (std::vector<double>{1.0, 2.0}));
}

TEST(Binder, ReadsEveryKindOfKey) {
  const Sample s = read(
      "gain: 2\ncount: 4\non: false\nmode: slow\nlimits: [3, 4]\npoints: [[0, 0, 1]]\n"
      "foot: {width: 0.2}\nitems:\n  - {name: a}\n  - {name: b, weight: 2}\npose: {knee: 0.3}\n");
  EXPECT_EQ(s.gain, 2.0);
  EXPECT_EQ(s.count, 4);
  EXPECT_FALSE(s.on);
  EXPECT_EQ(s.mode, "slow");
  EXPECT_EQ(s.limits[1], 4.0);
  EXPECT_EQ(s.points.at(0).at(2), 1.0);
  EXPECT_EQ(s.foot.width, 0.2);
  ASSERT_EQ(s.items.size(), 2u);
  EXPECT_EQ(s.items[0].weight, 1.0);  // the item's own default
  EXPECT_EQ(s.items[1].name, "b");
  ASSERT_EQ(s.pose.size(), 1u);
  EXPECT_EQ(s.pose[0].second, 0.3);
}

TEST(Binder, RenderedValuesReadBackEqual) {
  Sample s = read("gain: 2.25\nitems: [{name: a}]\n");
  s.items.clear();  // lists of mappings are documented as templates (their default is empty)
  const std::string text = om::renderValues<Sample>(s, describe, "sample");
  EXPECT_EQ(om::renderValues<Sample>(read(text), describe, "sample"), text);
  EXPECT_NE(text.find("gain: 2.25"), std::string::npos) << text;
  EXPECT_NE(text.find("(number, [0, 10], 1/s)"), std::string::npos) << text;
}

TEST(Binder, ErrorsNameFileLineColumnKeyAndSuggest) {
  EXPECT_EQ(error("gian: 1\n"), "s.yaml:1:1: gian: unknown key (did you mean 'gain'?)");
  EXPECT_EQ(error("foot:\n  widht: 1\n"), "s.yaml:2:3: foot.widht: unknown key (did you mean 'width'?)");
  EXPECT_EQ(error("gain: 11\n"), "s.yaml:1:7: gain: 11 is out of range [0, 10]");
  EXPECT_EQ(error("count: 2.5\n"), "s.yaml:1:8: count: expected an integer, got '2.5'");
  EXPECT_EQ(error("mode: fats\n"), "s.yaml:1:7: mode: 'fats' is not one of: fast, slow (did you mean 'fast'?)");
  EXPECT_EQ(error("items:\n  - {weight: 1}\n"), "s.yaml:2:5: items[0].name: missing required key");
  EXPECT_EQ(error("items:\n  - {name: a, wieght: 1}\n"),
            "s.yaml:2:15: items[0].wieght: unknown key (did you mean 'weight'?)");
  EXPECT_EQ(error("points: [[0, 0, x]]\n"), "s.yaml:1:17: points[0][2]: expected a number, got 'x'");
  EXPECT_EQ(error("limits: [1, .nan]\n"), "s.yaml:1:13: limits[1]: must be finite, got '.nan'");
  EXPECT_EQ(error("gain: 1\ngain: 2\n"), "s.yaml:2:1: gain: duplicate key (it is already set above in this mapping)");
  EXPECT_EQ(error("foot: 3\n"), "s.yaml:1:7: foot: expected a mapping, got '3'");
  EXPECT_NE(error("zzzzzz: 1\n").find("valid keys: gain, count"), std::string::npos);
}
