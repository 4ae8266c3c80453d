// Faults on a robot: targets, validation against the model, apply(), body condition,
// and the model file's servo thermal, sensor, scene and faults sections.
#include "models/faults.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

namespace regait::models {
namespace {

using nlohmann::json;

std::shared_ptr<const RobotModel> elvina() {
  static const auto model = load_model_file(std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json");
  return model;
}

json elvina_document() {
  return json::parse(to_json(*elvina()));
}

std::string validation_error(const std::string& faults) {
  try {
    validate_faults(*elvina(), FaultSet::parse(faults));
  } catch (const FaultError& e) {
    return e.what();
  }
  return "";
}

TEST(SensorChannels, ElvinaHasImuPsdCameraSwitchesAndServoReadouts) {
  const auto channels = sensor_channels(*elvina());
  ASSERT_EQ(channels.size(), 3u + 1 + 1 + 2 + 3 * 12);
  EXPECT_EQ(channels[0].name, "imu.orientation");
  EXPECT_EQ(channels[3].name, "psd");
  EXPECT_EQ(channels[4].name, "camera");
  EXPECT_EQ(channels[5].name, "foot_l.contact");
  EXPECT_EQ(channels[7].name, "hip_roll_l.position");
  EXPECT_EQ(channel_index(channels, "knee_l.temperature"), 7 + 3 * 2 + 2);
  EXPECT_EQ(channel_index(channels, "knee_l"), -1);
}

TEST(ValidateFaults, EachMismatchWithTheRobotIsRefusedWithItsMessage) {
  EXPECT_EQ(validation_error("knee_l:locked@120;ankle_roll_r:weak@0.4;psd:sensor_dead"), "");
  const std::pair<const char*, const char*> cases[] = {
      {"knee_x:limp", "fault 'knee_x:limp': unknown joint 'knee_x' on model 'elvina'"},
      {"lidar:sensor_dead", "fault 'lidar:sensor_dead': unknown sensor 'lidar' on model 'elvina'"},
      {"imu:sensor_dead", "fault 'imu:sensor_dead': unknown sensor 'imu' on model 'elvina' (its channels: "
                          "imu.orientation, imu.rate, imu.accel)"},
      {"psd:limp", "fault 'psd:limp': 'psd' is a sensor channel; limp applies to a joint"},
      {"knee_l:sensor_dead", "fault 'knee_l:sensor_dead': 'knee_l' is a joint; sensor_dead applies to a sensor "
                             "channel such as 'knee_l.position'"},
      {"knee_l:locked@0", "fault 'knee_l:locked@0': locked position 0 units"},
      {"foot_l.contact:sensor_noise@0.1", "fault 'foot_l.contact:sensor_noise@0.1': 'foot_l.contact' is an on/off switch"},
  };
  for (const auto& [text, prefix] : cases) {
    const std::string message = validation_error(text);
    EXPECT_EQ(message.substr(0, std::string(prefix).size()), prefix) << text << " -> " << message;
  }
}

TEST(Apply, IsPureAndTheHashNamesTheBodyCondition) {
  const RobotModel intact = *elvina();
  const FaultSet a = FaultSet::parse("knee_l:locked@120");
  const FaultSet b = FaultSet::parse("ankle_roll_r:weak@0.4");
  const RobotModel damaged = apply(intact, a.with(b));
  EXPECT_EQ(intact, *elvina());  // untouched
  EXPECT_EQ(damaged.faults, a.with(b));
  EXPECT_NE(content_hash(damaged), content_hash(intact));
  // The same condition reached in steps, or through a written file, hashes the same.
  EXPECT_EQ(content_hash(apply(apply(intact, a), b)), content_hash(damaged));
  const auto reread = parse_model(to_json(damaged), "");
  EXPECT_EQ(*reread, damaged);
  EXPECT_EQ(content_hash(*reread), content_hash(damaged));
  // Different parameters, different condition.
  EXPECT_NE(content_hash(apply(intact, FaultSet::parse("knee_l:locked@121"))),
            content_hash(apply(intact, a)));
  // A fault contradicting the damage the model already has is refused.
  EXPECT_THROW(apply(damaged, FaultSet::parse("knee_l:limp")), FaultError);
  EXPECT_EQ(apply(intact, FaultSet()), intact);
}

TEST(MirrorFaults, EachFaultMovesToTheOtherSide) {
  EXPECT_EQ(mirrored_name("knee_l"), "knee_r");
  EXPECT_EQ(mirrored_name("hip_roll_r"), "hip_roll_l");
  EXPECT_EQ(mirrored_name("foot_r.contact"), "foot_l.contact");
  EXPECT_EQ(mirrored_name("imu.rate"), "imu.rate");
  EXPECT_EQ(mirrored_name("torso"), "torso");
  EXPECT_EQ(mirrored_name("_l"), "_l");
  const FaultSet f = FaultSet::parse("ankle_roll_r:offset@-20;knee_l:locked@101;knee_l.position:sensor_noise@2");
  const FaultSet m = mirror_faults(*elvina(), f);
  EXPECT_EQ(m, FaultSet::parse("ankle_roll_l:offset@-20;knee_r:locked@101;knee_r.position:sensor_noise@2"));
  EXPECT_EQ(mirror_faults(*elvina(), m), f);
  EXPECT_EQ(mirror_faults(*elvina(), FaultSet::parse("imu.rate:sensor_dead")), FaultSet::parse("imu.rate:sensor_dead"));
  EXPECT_TRUE(mirror_faults(*elvina(), FaultSet()).empty());
}

TEST(BodyCondition, ResolvesEachKind) {
  const RobotModel damaged = apply(*elvina(), FaultSet::parse(
      "knee_l:locked@120;knee_r:limp;ankle_roll_r:weak@0.4;hip_roll_l:offset@-3;hip_roll_l:drift@0.2;"
      "psd:sensor_dead;imu.rate:sensor_noise@0.3;shoulder_l:locked"));
  const BodyCondition c = body_condition(damaged);
  const auto joint = [&](const char* name) { return c.joints[static_cast<std::size_t>(damaged.joint_index(name))]; };
  EXPECT_TRUE(joint("knee_l").locked);
  EXPECT_EQ(joint("knee_l").locked_units, 120);
  EXPECT_TRUE(joint("shoulder_l").locked);
  EXPECT_TRUE(std::isnan(joint("shoulder_l").locked_units));
  EXPECT_TRUE(joint("knee_r").limp);
  EXPECT_EQ(joint("ankle_roll_r").torque_factor, 0.4);
  EXPECT_EQ(joint("hip_roll_l").offset_units, -3);
  EXPECT_EQ(joint("hip_roll_l").drift_units_per_c, 0.2);
  const JointCondition intact = joint("hip_pitch_l");
  EXPECT_FALSE(intact.limp || intact.locked);
  EXPECT_EQ(intact.torque_factor, 1.0);
  EXPECT_EQ(intact.offset_units, 0.0);
  EXPECT_EQ(intact.drift_units_per_c, 0.0);  // elvina's own coefficient
  const auto channels = sensor_channels(damaged);
  EXPECT_TRUE(c.channels[static_cast<std::size_t>(channel_index(channels, "psd"))].dead);
  EXPECT_EQ(c.channels[static_cast<std::size_t>(channel_index(channels, "imu.rate"))].noise, 0.3);
  EXPECT_EQ(c.channels[static_cast<std::size_t>(channel_index(channels, "imu.accel"))].noise, 0.05);
}

std::string model_error(const json& document) {
  try {
    parse_model(document.dump(), "");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

TEST(ModelFile, FaultsKeyIsValidatedLikeAnyField) {
  json document = elvina_document();
  document["faults"] = "knee_l:limp";
  EXPECT_EQ(parse_model(document.dump(), "")->faults.to_string(), "knee_l:limp");
  document["faults"] = "knee_x:limp";
  EXPECT_EQ(model_error(document), "faults: fault 'knee_x:limp': unknown joint 'knee_x' on model 'elvina'");
  document["faults"] = 3;
  EXPECT_EQ(model_error(document), "faults: expected a string, got 3");
}

TEST(ModelFile, OldFilesLoadWithTheDefaultsAndNewKeysAreChecked) {
  json document = elvina_document();
  document.erase("sensors");
  document.erase("scene");
  document.erase("faults");
  document["world"].erase("ambient_c");
  for (auto& joint : document["joints"]) {
    for (const char* key : {"thermal_rise_c", "thermal_time_s", "drift_units_per_c", "shutdown_c", "resume_c",
                            "position_noise_units", "load_noise", "temperature_noise_c"}) {
      joint["servo"].erase(key);
    }
  }
  const auto plain = parse_model(document.dump(), "");
  EXPECT_FALSE(plain->sensors.imu.has_value());
  EXPECT_EQ(plain->joints[0].servo.thermal_rise_c, 0.0);
  EXPECT_EQ(plain->world.ambient_c, 25.0);
  EXPECT_EQ(sensor_channels(*plain).size(), 2u + 36);

  json bad = elvina_document();
  bad["joints"][2]["servo"]["resume_c"] = 80;
  EXPECT_EQ(model_error(bad), "joints[2].servo.resume_c: must be < shutdown_c 70, got 80");
  bad = elvina_document();
  bad["sensors"]["psd"]["max_range"] = 0.05;
  EXPECT_EQ(model_error(bad), "sensors.psd.max_range: must be > min_range 0.1, got 0.05");
  bad = elvina_document();
  bad["sensors"]["camera"]["up"] = {0, -1, 0};
  EXPECT_EQ(model_error(bad), "sensors.camera.up: must be orthogonal to direction");
  bad = elvina_document();
  bad["sensors"]["imu"]["body"] = "head";
  EXPECT_EQ(model_error(bad), "sensors.imu.body: unknown body 'head'");
  bad = elvina_document();
  bad["scene"]["obstacles"] = {{{"name", "wall"}, {"position", {0, -1, 0.2}}, {"size", {1, 0, 0.4}}}};
  EXPECT_EQ(model_error(bad), "scene.obstacles[0].size[1]: must be > 0, got 0");
  bad = elvina_document();
  bad["sensors"]["sonar"] = json::object();
  EXPECT_EQ(model_error(bad), "sensors.sonar: unknown key");
}

TEST(ModelFile, SceneAndSensorsRoundTrip) {
  json document = elvina_document();
  document["scene"]["obstacles"] = {{{"name", "wall"}, {"position", {0, -0.6, 0.2}}, {"size", {1, 0.02, 0.4}}}};
  const auto model = parse_model(document.dump(), "");
  ASSERT_EQ(model->scene.obstacles.size(), 1u);
  EXPECT_EQ(model->scene.obstacles[0].name, "wall");
  EXPECT_EQ(*parse_model(to_json(*model), ""), *model);
  EXPECT_NE(content_hash(*model), content_hash(*elvina()));
}

}  // namespace
}  // namespace regait::models
