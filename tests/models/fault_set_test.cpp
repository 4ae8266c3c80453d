// FaultSet: canonical order and string, JSON form, and every refusal with its message.
#include "models/fault_set.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace regait::models {
namespace {

std::string error_of(std::string_view text) {
  try {
    FaultSet::parse(text);
  } catch (const FaultError& e) {
    return e.what();
  }
  return "";
}

TEST(FaultSet, CanonicalStringIsSortedAndRoundTrips) {
  const FaultSet set = FaultSet::parse("knee_l:locked@120;ankle_roll_r:weak@0.4");
  EXPECT_EQ(set.to_string(), "ankle_roll_r:weak@0.4;knee_l:locked@120");
  EXPECT_EQ(FaultSet::parse(set.to_string()), set);
  ASSERT_EQ(set.size(), 2u);
  EXPECT_EQ(set.faults()[0].target, "ankle_roll_r");
  EXPECT_EQ(set.faults()[0].kind, FaultKind::weak);
  EXPECT_EQ(set.faults()[0].params, std::vector<double>{0.4});
}

TEST(FaultSet, EveryKindRoundTripsThroughStringAndJson) {
  const std::string canonical =
      "hip_roll_l:offset@-3.5;imu.rate:sensor_noise@0.02;knee_l:drift@0.05;knee_l:locked;"
      "knee_l.position:sensor_dead;knee_r:limp;shoulder_l:locked@200;shoulder_r:weak@0.25";
  const FaultSet set = FaultSet::parse(canonical);
  EXPECT_EQ(set.to_string(), canonical);
  EXPECT_EQ(FaultSet::from_json(set.to_json()), set);
  EXPECT_EQ(FaultSet::from_json(nlohmann::json{{"faults", set.to_json()}}), set);
  EXPECT_EQ(FaultSet::from_json(nlohmann::json::parse(set.to_json().dump())).to_string(), canonical);
}

TEST(FaultSet, NumbersAreWrittenInTheirShortestForm) {
  EXPECT_EQ(FaultSet::parse("a:locked@120.0").to_string(), "a:locked@120");
  EXPECT_EQ(FaultSet::parse("a:offset@-0").to_string(), "a:offset@0");
  EXPECT_EQ(FaultSet::parse("a:drift@1e-3").to_string(), "a:drift@0.001");
  EXPECT_EQ(FaultSet::parse("a:weak@0.1").to_string(), "a:weak@0.1");
}

TEST(FaultSet, EmptyAndWhitespace) {
  EXPECT_TRUE(FaultSet::parse("").empty());
  EXPECT_TRUE(FaultSet::parse("  ").empty());
  EXPECT_EQ(FaultSet::parse(" knee_l:limp ; hip_roll_l:limp\n").to_string(), "hip_roll_l:limp;knee_l:limp");
  EXPECT_EQ(FaultSet().to_string(), "");
}

TEST(FaultSet, WithAndWithout) {
  const FaultSet a = FaultSet::parse("knee_l:limp");
  const FaultSet b = FaultSet::parse("knee_r:weak@0.5;knee_l:offset@2");
  EXPECT_EQ(a.with(b).to_string(), "knee_l:limp;knee_l:offset@2;knee_r:weak@0.5");
  EXPECT_EQ(a.with(a), a);  // the same fault twice counts once
  EXPECT_EQ(a.with(b).without(FaultSet::parse("knee_r:weak@0.9")).to_string(), "knee_l:limp;knee_l:offset@2");
  EXPECT_THROW(a.with(FaultSet::parse("knee_l:weak@0.5")), FaultError);
  EXPECT_THROW(a.with(FaultSet::parse("knee_l:locked@100")), FaultError);
}

TEST(FaultSetErrors, EachInvalidCaseIsRefusedWithItsMessage) {
  const std::pair<const char*, const char*> cases[] = {
      {"knee_l:broken", "fault 'knee_l:broken': unknown fault kind 'broken'"},
      {"knee_l", "fault 'knee_l': expected \"target:kind\""},
      {":limp", "fault ':limp': empty target name"},
      {"kn ee:limp", "fault 'kn ee:limp': target name 'kn ee' may hold only"},
      {"knee_l:weak", "fault 'knee_l:weak': weak takes exactly 1 parameter, got 0"},
      {"knee_l:limp@1", "fault 'knee_l:limp@1': limp takes no parameter, got 1"},
      {"knee_l:locked@1,2", "fault 'knee_l:locked@1,2': locked takes at most 1 parameter, got 2"},
      {"knee_l:weak@1.5", "fault 'knee_l:weak@1.5': weak factor must be > 0 and < 1, got 1.5"},
      {"knee_l:weak@0", "fault 'knee_l:weak@0': weak factor must be > 0 and < 1, got 0"},
      {"knee_l:locked@300", "fault 'knee_l:locked@300': locked position (servo units) must be in [0, 255], got 300"},
      {"knee_l:offset@65", "fault 'knee_l:offset@65': offset (servo units) must be in [-64, 64], got 65"},
      {"knee_l:drift@3", "fault 'knee_l:drift@3': drift coefficient (units/°C) must be in [-2, 2], got 3"},
      {"psd:sensor_noise@-1", "fault 'psd:sensor_noise@-1': noise sigma must be in [0, 1000], got -1"},
      {"knee_l:locked@x", "fault 'knee_l:locked@x': parameter 'x' is not a finite number"},
      {"knee_l:locked@nan", "fault 'knee_l:locked@nan': parameter 'nan' is not a finite number"},
      {"knee_l:locked@", "fault 'knee_l:locked@': parameter '' is not a finite number"},
      {"knee_l:limp;", "fault set 'knee_l:limp;': empty entry (stray ';')"},
      {"knee_l:limp;knee_l:weak@0.5",
       "faults 'knee_l:limp' and 'knee_l:weak@0.5': contradictory on 'knee_l' (at most one of locked, limp, weak"},
      {"knee_l:locked@100;knee_l:limp", "faults 'knee_l:limp' and 'knee_l:locked@100': contradictory on 'knee_l'"},
      {"knee_l:offset@1;knee_l:offset@2", "faults 'knee_l:offset@1' and 'knee_l:offset@2': two offset faults on 'knee_l'"},
      {"psd:sensor_dead;psd:sensor_noise@0.1",
       "faults 'psd:sensor_dead' and 'psd:sensor_noise@0.1': contradictory on 'psd' (a dead sensor has no noise)"},
      {"x:limp;x:sensor_dead", "faults 'x:limp' and 'x:sensor_dead': 'x' cannot be both a joint and a sensor channel"},
  };
  for (const auto& [text, prefix] : cases) {
    const std::string message = error_of(text);
    EXPECT_EQ(message.substr(0, std::string(prefix).size()), prefix) << text << " -> " << message;
  }
}

TEST(FaultSetErrors, JsonFormNamesTheElement) {
  const auto json_error = [](const std::string& text) {
    try {
      FaultSet::from_json(nlohmann::json::parse(text));
    } catch (const FaultError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(json_error(R"([{"target": "knee_l"}])"), "faults[0].kind: expected a fault kind name");
  EXPECT_EQ(json_error(R"([{"target": "knee_l", "kind": "melted"}])"), "faults[0].kind: unknown fault kind 'melted'");
  EXPECT_EQ(json_error(R"([{"target": "knee_l", "kind": "limp", "colour": 1}])"), "faults[0].colour: unknown key");
  EXPECT_EQ(json_error(R"([{"target": "knee_l", "kind": "weak", "params": ["a"]}])"),
            "faults[0].params: expected numbers, got \"a\"");
  EXPECT_EQ(json_error(R"({"fault": []})"), "faults JSON: fault: unknown key");
  EXPECT_EQ(json_error(R"(3)"), "faults JSON: expected an array of faults, got 3");
  EXPECT_NE(json_error(R"([{"target": "knee_l", "kind": "weak", "params": [2]}])").find("weak factor"), std::string::npos);
}

}  // namespace
}  // namespace regait::models
