#include "cases/json.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>

namespace mg::cases {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

Json sample() {
  Json root = Json::object();
  root["case"] = "demo";
  root["steps"] = std::int64_t{400000};
  Json inverters = Json::array();
  Json inv = Json::object();
  inv["name"] = "inv1";
  Json windows = Json::array();
  Json w = Json::object();
  w["name"] = "steady";
  Json phases = Json::array();
  for (const char* p : {"a", "b", "c"}) {
    Json ph = Json::object();
    ph["phase"] = p;
    ph["e_line_V"] = p[0] == 'b' ? 0.25 : 0.5;
    ph["settle_s"] = numberOrNull(kNaN);
    phases.push_back(std::move(ph));
  }
  w["phases"] = std::move(phases);
  w["v_rms_V"] = Json::array({1.0, 2.0, 3.0});
  windows.push_back(std::move(w));
  inv["windows"] = std::move(windows);
  inverters.push_back(std::move(inv));
  root["inverters"] = std::move(inverters);
  return root;
}

// The whole layout: keys in insertion order, two-space indentation, scalar arrays on one line,
// arrays of objects one element per line, whole numbers without a decimal point, a final newline.
TEST(Json, TextLayoutIsTodaysByteForByte) {
  EXPECT_EQ(jsonText(sample()),
            "{\n"
            "  \"case\": \"demo\",\n"
            "  \"steps\": 400000,\n"
            "  \"inverters\": [\n"
            "    {\n"
            "      \"name\": \"inv1\",\n"
            "      \"windows\": [\n"
            "        {\n"
            "          \"name\": \"steady\",\n"
            "          \"phases\": [\n"
            "            {\n"
            "              \"phase\": \"a\",\n"
            "              \"e_line_V\": 0.5,\n"
            "              \"settle_s\": null\n"
            "            },\n"
            "            {\n"
            "              \"phase\": \"b\",\n"
            "              \"e_line_V\": 0.25,\n"
            "              \"settle_s\": null\n"
            "            },\n"
            "            {\n"
            "              \"phase\": \"c\",\n"
            "              \"e_line_V\": 0.5,\n"
            "              \"settle_s\": null\n"
            "            }\n"
            "          ],\n"
            "          \"v_rms_V\": [1, 2, 3]\n"
            "        }\n"
            "      ]\n"
            "    }\n"
            "  ]\n"
            "}\n");
}

TEST(Json, EmptyAndNestedContainers) {
  Json j = Json::object();
  j["empty_list"] = Json::array();
  j["empty_object"] = Json::object();
  j["nested"] = Json::array({Json::array(), Json::array({1, 2}), Json::object()});
  j["mixed"] = Json::array({1, "x", true, nullptr});
  EXPECT_EQ(jsonText(j),
            "{\n"
            "  \"empty_list\": [],\n"
            "  \"empty_object\": {},\n"
            "  \"nested\": [\n"
            "    [],\n"
            "    [1, 2],\n"
            "    {}\n"
            "  ],\n"
            "  \"mixed\": [1, \"x\", true, null]\n"
            "}\n");
  EXPECT_EQ(jsonText(Json::object()), "{}\n");
  EXPECT_EQ(jsonText(Json()), "null\n");
}

// Every number through formatNumber, whether the library stores it as a double, a signed or an
// unsigned integer; NaN and infinity as null.
TEST(Json, NumbersAsFormatNumberAndNullWhenNotFinite) {
  Json j = Json::array(
      {230.0, 0.1, 2e-6, -123.456, 4e21, std::int64_t{-7}, std::uint64_t{200000}, 1, false});
  EXPECT_TRUE(j[5].is_number_integer() && !j[5].is_number_unsigned());
  EXPECT_TRUE(j[6].is_number_unsigned());
  EXPECT_EQ(jsonText(j), "[230, 0.1, 2e-06, -123.456, 4e+21, -7, 200000, 1, false]\n");
  // Integers print as their double would, as they always have (a double held every number).
  EXPECT_EQ(jsonText(Json(std::int64_t{1000000000000000})), "1e+15\n");
  const Json not_finite = Json::array({kNaN, kInf, -kInf});
  EXPECT_EQ(jsonText(not_finite), "[null, null, null]\n");
  EXPECT_TRUE(numberOrNull(kNaN).is_null());
  EXPECT_TRUE(numberOrNull(kInf).is_null());
  EXPECT_TRUE(numberOrNull(-kInf).is_null());
  EXPECT_EQ(numberOrNull(0.5).get<double>(), 0.5);
}

TEST(Json, FormatNumberReadsBackExactly) {
  for (double x : {0.1, 1e-6, 2.0 / 3.0, -123.456, 4e21, 5e-324, 1.7976931348623157e308})
    EXPECT_EQ(std::strtod(formatNumber(x).c_str(), nullptr), x) << formatNumber(x);
  EXPECT_EQ(formatNumber(400000.0), "400000");
  EXPECT_EQ(formatNumber(999999999999999.0), "999999999999999");
  EXPECT_EQ(formatNumber(1e15), "1e+15");
  EXPECT_EQ(formatNumber(2e-6), "2e-06");
  EXPECT_EQ(formatNumber(-0.0), "-0");
}

TEST(Json, StringsEscapeQuotesBackslashesAndControlCharacters) {
  Json j = Json::object();
  j["s"] = std::string("a\"b\\c\nd\re\tf\x01g\x1f") + std::string(1, '\0');
  j["key \"q\""] = "\xc3\xa9/";  // UTF-8 and '/' stay as they are
  EXPECT_EQ(jsonText(j),
            "{\n"
            "  \"s\": \"a\\\"b\\\\c\\nd\\re\\tf\\u0001g\\u001f\\u0000\",\n"
            "  \"key \\\"q\\\"\": \"\xc3\xa9/\"\n"
            "}\n");
  // And the text reads back to the same value.
  EXPECT_EQ(Json::parse(jsonText(j)), j);
}

TEST(Json, ScalarTextForCsvCells) {
  EXPECT_EQ(scalarText(Json()), "");
  EXPECT_EQ(scalarText(Json(true)), "true");
  EXPECT_EQ(scalarText(Json(230.0)), "230");
  EXPECT_EQ(scalarText(Json(std::int64_t{200000})), "200000");
  EXPECT_EQ(scalarText(Json(kNaN)), "");
  EXPECT_EQ(scalarText(Json("a,b")), "a,b");  // unquoted: the CSV writer quotes
  EXPECT_EQ(scalarText(Json::array({1, 2})), "[1, 2]\n");
}

TEST(Json, PathLookUpByIndexNameAndKey) {
  const Json root = sample();
  std::string error;
  const Json* v = at(root, "inverters[inv1].windows[steady].phases[b].e_line_V", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->get<double>(), 0.25);
  v = at(root, "inverters[0].windows[name=steady].phases[phase=a].e_line_V", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->get<double>(), 0.5);
  v = at(root, "inverters[inv1].windows[steady].v_rms_V[2]", &error);
  ASSERT_NE(v, nullptr) << error;
  EXPECT_EQ(v->get<double>(), 3.0);
  ASSERT_NE(at(root, "steps", &error), nullptr);
  EXPECT_EQ(scalarText(*at(root, "steps", &error)), "400000");
  EXPECT_EQ(scalarText(*at(root, "inverters[inv1].windows[steady].phases[a].settle_s", &error)),
            "");
  EXPECT_EQ(at(root, "", &error), &root);
  EXPECT_EQ(at(root, "steps", nullptr), &root["steps"]);  // no error wanted
}

TEST(Json, PathLookUpSaysWhatIsMissing) {
  const Json root = sample();
  std::string error;
  auto missing = [&](const std::string& path) {
    error.clear();
    EXPECT_EQ(at(root, path, &error), nullptr) << path;
    return error;
  };
  EXPECT_EQ(missing("inverters[inv9].name"),
            "'inverters[inv9].name': inverters has no element [inv9] (it has: inv1)");
  EXPECT_EQ(missing("inverters[3]"), "'inverters[3]': inverters has 1 elements, no [3]");
  EXPECT_EQ(missing("inverters[99999999999999999999999]"),
            "'inverters[99999999999999999999999]': inverters has 1 elements, no "
            "[99999999999999999999999]");
  EXPECT_EQ(missing("wall"), "'wall': no 'wall' in the summary (it has: case, steps, inverters)");
  EXPECT_EQ(missing("inverters[inv1].windows[steady].phases[phase=d]"),
            "'inverters[inv1].windows[steady].phases[phase=d]': "
            "inverters[inv1].windows[steady].phases has no element [phase=d] (it has: a, b, c)");
  EXPECT_EQ(missing("inverters[inv1].windows[steady].phases[name=a]"),
            "'inverters[inv1].windows[steady].phases[name=a]': "
            "inverters[inv1].windows[steady].phases has no element [name=a] (it has: a, b, c)");
  EXPECT_EQ(missing("[0]"), "'[0]': the top is not a list");
  EXPECT_EQ(missing("case[0]"), "'case[0]': case is not a list");
  EXPECT_EQ(missing("steps.x"), "'steps.x': steps has no fields");
  EXPECT_EQ(missing("inverters[0"), "'inverters[0': missing ']'");
  EXPECT_EQ(missing("inverters[0]..name"), "'inverters[0]..name': empty key after 'inverters[0]'");
  EXPECT_EQ(missing("inverters[0].windows[0].nope"),
            "'inverters[0].windows[0].nope': no 'nope' in inverters[0].windows[0] (it has: name, "
            "phases, v_rms_V)");
  Json empty = Json::object();
  EXPECT_EQ(at(empty, "x", &error), nullptr);
  EXPECT_EQ(error, "'x': no 'x' in the summary (it has: (none))");
}

// summary.json's sharing list, whose entries are named by "window" (issue 15: the documented
// sharing[window=after_step].p_error said "(it has: )").
Json sharingSample() {
  Json root = Json::object();
  Json sharing = Json::array();
  for (const auto& [w, p] : {std::pair{"steady", 0.01}, std::pair{"after_step", 0.02}}) {
    Json e = Json::object();
    e["window"] = w;
    e["inverters"] = Json::array({"inv1", "inv2"});
    e["p_error"] = p;
    e["cycles"] = std::int64_t{10};
    e["ok"] = true;
    sharing.push_back(std::move(e));
  }
  root["sharing"] = std::move(sharing);
  Json unnamed = Json::array();
  unnamed.push_back(Json::object({{"t0_s", 0.5}, {"x", 1.0}}));
  unnamed.push_back(Json::object({{"t0_s", 1.5}, {"x", 2.0}}));
  root["unnamed"] = std::move(unnamed);
  return root;
}

TEST(Json, PathSelectorsByAnyKeyOfTheElements) {
  const Json root = sharingSample();
  std::string error;
  auto value = [&](const std::string& path) {
    const Json* v = at(root, path, &error);
    EXPECT_NE(v, nullptr) << path << ": " << error;
    return v ? v->get<double>() : -1.0;
  };
  EXPECT_EQ(value("sharing[window=after_step].p_error"), 0.02);  // [key=value], string field
  EXPECT_EQ(value("sharing[after_step].p_error"), 0.02);         // [name]: "window" names it
  EXPECT_EQ(value("sharing[0].p_error"), 0.01);                  // [index]
  EXPECT_EQ(value("sharing[cycles=10].p_error"), 0.01);          // a whole number, first match
  EXPECT_EQ(value("sharing[ok=true].p_error"), 0.01);            // a bool
  EXPECT_EQ(value("unnamed[t0_s=1.5].x"), 2.0);                  // a number as formatNumber
  EXPECT_EQ(at(root, "sharing[window=fault].p_error", &error), nullptr);
  EXPECT_EQ(error,
            "'sharing[window=fault].p_error': sharing has no element [window=fault] (it has: "
            "steady, after_step)");
  EXPECT_EQ(at(root, "unnamed[t0_s=2]", &error), nullptr);
  EXPECT_EQ(error,
            "'unnamed[t0_s=2]': unnamed has no element [t0_s=2] (it has: [0] to [1]; [key=value] "
            "by t0_s, x)");
  EXPECT_EQ(at(root, "sharing[inverters=inv1]", &error), nullptr);  // a list is no key
}

}  // namespace
}  // namespace mg::cases
