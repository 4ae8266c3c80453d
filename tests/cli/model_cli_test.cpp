// regait model validate / show / apply, and --faults for replay and evolve, through the
// real binary.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_test_util.hpp"

namespace {

using cli_test::read;
using cli_test::regait;
using cli_test::Result;
using cli_test::scratch;
using nlohmann::json;

const std::string kElvina = std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json";
const std::string kGait = std::string(REGAIT_SOURCE_DIR) + "/models/gaits/elvina-static.gait";

TEST(ModelCli, EverySubcommandHasHelp) {
  for (const char* sub : {"validate", "show", "apply"}) {
    const Result r = regait(std::string("model ") + sub + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("usage: regait model " + std::string(sub)), std::string::npos) << r.out;
  }
  const Result r = regait("model --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("validate FILE"), std::string::npos);
  EXPECT_EQ(regait("model melt x").status, 2);
}

TEST(ModelCli, ValidateAcceptsTheShippedModelAndRefusesABadOneWithItsPath) {
  Result r = regait("model validate " + kElvina);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("ok: model 'elvina'"), std::string::npos) << r.out;

  const auto dir = scratch("model-validate");
  json document = json::parse(read(kElvina));
  document["joints"][2]["servo_overrides"] = {{"resume_c", 99}};
  std::ofstream(dir / "bad.json") << document.dump();
  r = regait("model validate " + (dir / "bad.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.json: joints[2].servo_overrides.resume_c: must be < shutdown_c 70, got 99"),
            std::string::npos)
      << r.err;
  document = json::parse(read(kElvina));
  document["faults"] = "knee_l:melted";
  std::ofstream(dir / "bad-faults.json") << document.dump();
  r = regait("model validate " + (dir / "bad-faults.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("faults: fault 'knee_l:melted': unknown fault kind 'melted'"), std::string::npos) << r.err;
}

TEST(ModelCli, ShowPrintsTablesWithTheFaultsApplied) {
  const Result r = regait("model show " + kElvina + " --faults 'knee_l:locked@120;psd:sensor_dead'");
  EXPECT_EQ(r.status, 0) << r.err;
  for (const char* text : {"bodies", "joints and servos", "sensors", "knee_l", "locked@120", "imu.rate",
                           "knee_l.temperature", "faults  knee_l:locked@120;psd:sensor_dead"}) {
    EXPECT_NE(r.out.find(text), std::string::npos) << text << "\n" << r.out;
  }
}

TEST(ModelCli, ShowJsonHasNamedArrays) {
  const Result r = regait("model show " + kElvina + " --json --faults ankle_roll_r:weak@0.5");
  ASSERT_EQ(r.status, 0) << r.err;
  const json out = json::parse(r.out);
  for (const char* key : {"bodies", "joints", "servos", "sensors"}) {
    ASSERT_TRUE(out[key].is_array()) << key;
    ASSERT_FALSE(out[key].empty()) << key;
    for (const json& element : out[key]) EXPECT_TRUE(element["name"].is_string()) << key;
  }
  EXPECT_EQ(out["joints"].size(), 12u);
  EXPECT_EQ(out["faults"], "ankle_roll_r:weak@0.5");
  for (const json& servo : out["servos"]) {
    if (servo["name"] == "ankle_roll_r") {
      EXPECT_DOUBLE_EQ(servo["effective_stall_torque"].get<double>(), 0.4);
    }
  }
}

TEST(ModelCli, ApplyWritesAModelThatNamesItsBodyCondition) {
  const auto dir = scratch("model-apply");
  const auto out = dir / "damaged.json";
  Result r = regait("model apply " + kElvina + " --faults 'knee_l:limp;hip_roll_r:offset@4' --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const json printed = json::parse(r.out);
  EXPECT_EQ(printed["faults"], "hip_roll_r:offset@4;knee_l:limp");
  r = regait("model validate " + out.string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("faults hip_roll_r:offset@4;knee_l:limp, hash " + printed["hash"].get<std::string>()),
            std::string::npos)
      << r.out;
  // The same faults from a JSON file give the same body.
  std::ofstream(dir / "faults.json") << R"([{"target": "knee_l", "kind": "limp"},
                                            {"target": "hip_roll_r", "kind": "offset", "params": [4]}])";
  r = regait("model apply " + kElvina + " --faults " + (dir / "faults.json").string() + " --out " +
             (dir / "again.json").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["hash"], printed["hash"]);
  // Contradicting the damage it already has is refused.
  r = regait("model apply " + out.string() + " --faults knee_l:weak@0.5 --out " + (dir / "x.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("contradictory on 'knee_l'"), std::string::npos) << r.err;
  r = regait("model apply " + kElvina + " --out " + (dir / "x.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("missing --faults SPEC"), std::string::npos) << r.err;
}

TEST(ModelCli, BadFaultsAreRefusedWithTheirMessage) {
  const std::pair<const char*, const char*> cases[] = {
      {"knee_x:limp", "unknown joint 'knee_x'"},
      {"knee_l:weak@2", "weak factor must be > 0 and < 1, got 2"},
      {"knee_l:limp\\;knee_l:locked", "contradictory on 'knee_l'"},
      {"knee_l:rusty", "unknown fault kind 'rusty'"},
  };
  for (const auto& [spec, message] : cases) {
    const Result r = regait("replay --gait " + kGait + " --ticks 10 --faults " + spec);
    EXPECT_EQ(r.status, 2) << spec;
    EXPECT_NE(r.err.find(message), std::string::npos) << spec << ": " << r.err;
  }
}

double fitness_of(const std::string& args) {
  const Result r = regait(args + " --json");
  EXPECT_EQ(r.status, 0) << args << "\n" << r.err;
  return r.status == 0 ? json::parse(r.out)["fitness"].get<double>() : 0.0;
}

TEST(ModelCli, AGenomeEvolvedOnTheIntactBodyScoresDifferentlyOnADamagedOne) {
  const auto dir = scratch("model-evolve");
  const auto config = cli_test::small_config(dir);
  Result r = regait("evolve --config " + config.string() + " --tournaments 10 --seed 3 --quiet --no-archive --out " +
                    (dir / "run").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string genome = (dir / "run" / "best.genome").string();
  const double intact = fitness_of("replay " + genome);
  const double damaged = fitness_of("replay " + genome + " --faults 'knee_l:limp;knee_r:limp'");
  EXPECT_NE(intact, damaged);
  EXPECT_LT(damaged, intact);
  // The hand-made gait too, over its 20 s.
  EXPECT_LT(fitness_of("replay --gait " + kGait + " --faults hip_roll_l:weak@0.2"), fitness_of("replay --gait " + kGait));

  // Evolution on a damaged body records it.
  r = regait("evolve --config " + config.string() + " --tournaments 2 --quiet --no-archive --faults knee_l:limp --out " +
             (dir / "damaged").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(read(dir / "damaged" / "summary.json"))["faults"], "knee_l:limp");
}

TEST(ModelCli, ReplayTrajectoryRecordsTemperaturesAndSensorReadings) {
  const auto dir = scratch("model-trajectory");
  const auto csv = dir / "t.csv";
  const Result r = regait("replay --gait " + kGait + " --ticks 50 --faults psd:sensor_dead --trajectory " + csv.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string text = read(csv);
  const std::string header = text.substr(0, text.find('\n'));
  for (const char* column : {"knee_l_target", "knee_l_position", "knee_l_temperature_c", "knee_l_read_position",
                             "knee_l_read_load", "knee_l_errors", "foot_l_switch", "imu_roll", "imu_accel_up",
                             "psd_m", "camera_visible", "camera_bearing_h"}) {
    EXPECT_NE(header.find(column), std::string::npos) << column;
  }
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 51);
}

}  // namespace
