#include "cases/json.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace mg::cases {
namespace {

Json sample() {
  Json root = Json::object();
  root.set("case", "demo");
  root.set("steps", 400000);
  Json inverters = Json::array();
  Json inv = Json::object();
  inv.set("name", "inv1");
  Json windows = Json::array();
  Json w = Json::object();
  w.set("name", "steady");
  Json phases = Json::array();
  for (const char* p : {"a", "b", "c"}) {
    Json ph = Json::object();
    ph.set("phase", p);
    ph.set("e_line_V", p[0] == 'b' ? 0.25 : 0.5);
    ph.set("settle_s", Json::numberOrNull(std::numeric_limits<double>::quiet_NaN()));
    phases.push(std::move(ph));
  }
  w.set("phases", std::move(phases));
  Json rms = Json::array();
  rms.push(1.0);
  rms.push(2.0);
  rms.push(3.0);
  w.set("v_rms_V", std::move(rms));
  windows.push(std::move(w));
  inv.set("windows", std::move(windows));
  inverters.push(std::move(inv));
  root.set("inverters", std::move(inverters));
  return root;
}

TEST(Json, DumpKeepsOrderWritesNullForNaNAndIntegersAsIntegers) {
  const std::string text = sample().dump();
  EXPECT_EQ(text.find("\"case\": \"demo\""), 4u);
  EXPECT_NE(text.find("\"steps\": 400000,"), std::string::npos);
  EXPECT_NE(text.find("\"settle_s\": null"), std::string::npos);
  EXPECT_NE(text.find("\"v_rms_V\": [1, 2, 3]"), std::string::npos);
  EXPECT_LT(text.find("\"case\""), text.find("\"steps\""));
  EXPECT_EQ(text.back(), '\n');
}

TEST(Json, NumbersReadBackExactly) {
  for (double x : {0.1, 1e-6, 2.0 / 3.0, -123.456, 4e21}) EXPECT_EQ(std::stod(formatNumber(x)), x);
  EXPECT_EQ(formatNumber(400000.0), "400000");
  EXPECT_EQ(formatNumber(2e-6), "2e-06");
}

TEST(Json, StringsAreEscaped) {
  Json j = Json::object();
  j.set("s", "a\"b\\c\nd\x01");
  EXPECT_NE(j.dump().find(R"("a\"b\\c\nd\u0001")"), std::string::npos);
}

TEST(Json, PathLookUpByIndexNameAndKey) {
  const Json root = sample();
  std::string error;
  const Json* v = root.at("inverters[inv1].windows[steady].phases[b].e_line_V", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->number(), 0.25);
  v = root.at("inverters[0].windows[name=steady].phases[phase=a].e_line_V", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->number(), 0.5);
  v = root.at("inverters[inv1].windows[steady].v_rms_V[2]", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->number(), 3.0);
  EXPECT_EQ(root.at("steps", &error)->scalarText(), "400000");
  EXPECT_EQ(root.at("inverters[inv1].windows[steady].phases[a].settle_s", &error)->scalarText(),
            "");
}

TEST(Json, PathLookUpSaysWhatIsMissing) {
  const Json root = sample();
  std::string error;
  EXPECT_EQ(root.at("inverters[inv9].name", &error), nullptr);
  EXPECT_EQ(error, "'inverters[inv9].name': inverters has no element [inv9] (it has: inv1)");
  EXPECT_EQ(root.at("inverters[3]", &error), nullptr);
  EXPECT_EQ(error, "'inverters[3]': inverters has 1 elements, no [3]");
  EXPECT_EQ(root.at("wall", &error), nullptr);
  EXPECT_EQ(error, "'wall': no 'wall' in the summary (it has: case, steps, inverters)");
}

}  // namespace
}  // namespace mg::cases
