#include "models/robot_model.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include <unistd.h>

#include "models/sha256.hpp"

namespace regait::models {
namespace {

using nlohmann::json;

// A small valid biped: a torso and two legs of six links each (13 bodies, 12 joints),
// like the real robot but with round numbers. Tests mutate it to make each error.
json biped_document() {
  json bodies = json::array();
  json joints = json::array();
  bodies.push_back({{"name", "torso"},
                    {"mass", 0.5},
                    {"position", {0.0, 0.0, 0.30}},
                    {"shape", {{"kind", "box"}, {"size", {0.10, 0.06, 0.08}}, {"offset", {0, 0, 0}}}},
                    {"extra_geoms", {{{"kind", "sphere"}, {"size", {0.03}}, {"offset", {0, 0, 0.06}}}}},
                    {"foot", false}});
  const char* const link_names[] = {"hip_yaw", "hip_roll", "thigh", "shin", "ankle", "foot"};
  const char* const joint_names[] = {"hip_yaw", "hip_roll", "hip_pitch",
                                     "knee",    "ankle_pitch", "ankle_roll"};
  const double axes[6][3] = {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}, {1, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  for (const std::string side : {"l", "r"}) {
    const double x = side == "l" ? 0.03 : -0.03;
    std::string parent = "torso";
    for (int link = 0; link < 6; ++link) {
      const std::string child = std::string(link_names[link]) + "_" + side;
      const double z = 0.24 - 0.04 * link;
      const bool is_foot = link == 5;
      bodies.push_back({{"name", child},
                        {"mass", 0.05},
                        {"position", {x, 0.0, z}},
                        {"shape", is_foot ? json{{"kind", "box"}, {"size", {0.04, 0.08, 0.01}}}
                                          : json{{"kind", "capsule"}, {"size", {0.01, 0.02}}}},
                        {"foot", is_foot}});
      joints.push_back({{"name", std::string(joint_names[link]) + "_" + side},
                        {"parent", parent},
                        {"child", child},
                        {"anchor", {x, 0.0, z + 0.02}},
                        {"axis", {axes[link][0], axes[link][1], axes[link][2]}},
                        {"limits", {-1.5, 1.5}},
                        {"start_units", 128},
                        {"servo", "leg"}});
      parent = child;
    }
  }
  return {{"name", "test_biped"},
          {"world", {{"gravity", -9.81}, {"stepper", "quickstep"}}},
          {"servo_types",
           {{"leg",
             {{"neutral_units", 128},
              {"rad_per_unit", 0.0123},
              {"direction", 1},
              {"max_speed", 5.2},
              {"stall_torque", 0.8},
              {"gain", 20},
              {"rotor_inertia", 1e-4}}}}},
          {"bodies", bodies},
          {"joints", joints},
          {"head", {{"body", "torso"}, {"offset", {0, 0, 0.06}}}},
          {"torso", "torso"}};
}

std::shared_ptr<const RobotModel> parse(const json& document) {
  return parse_model(document.dump(), "");
}

// The message of the ModelError that parsing `document` throws, or "" if none.
std::string error_of(const json& document) {
  try {
    parse(document);
  } catch (const ModelError& error) {
    return error.what();
  }
  return "";
}

// Applies `mutate` to a valid document and expects an error starting with `prefix`.
void expect_error(const std::function<void(json&)>& mutate, const std::string& prefix) {
  json document = biped_document();
  mutate(document);
  const std::string message = error_of(document);
  EXPECT_EQ(message.substr(0, prefix.size()), prefix) << "full message: " << message;
}

TEST(RobotModel, ParsesValidBiped) {
  const auto model = parse(biped_document());
  EXPECT_EQ(model->name, "test_biped");
  ASSERT_EQ(model->bodies.size(), 13u);
  ASSERT_EQ(model->joints.size(), static_cast<std::size_t>(kJointCount));
  EXPECT_EQ(model->body_index("shin_r"), 10);
  EXPECT_EQ(model->body_index("no_such_body"), -1);
  EXPECT_EQ(model->joint_index("knee_l"), 3);
  EXPECT_EQ(model->joint_index("no_such_joint"), -1);
  EXPECT_DOUBLE_EQ(model->total_mass(), 0.5 + 12 * 0.05);  // kg
  EXPECT_EQ(model->head_body, 0);
  EXPECT_EQ(model->torso_body, 0);
  EXPECT_EQ(model->head_offset, Eigen::Vector3d(0, 0, 0.06));

  const Joint& knee = model->joints[3];
  EXPECT_EQ(knee.parent, model->body_index("thigh_l"));
  EXPECT_EQ(knee.child, model->body_index("shin_l"));
  EXPECT_DOUBLE_EQ(knee.servo.rad_per_unit, 0.0123);
  EXPECT_DOUBLE_EQ(knee.servo.stall_torque, 0.8);
  EXPECT_EQ(knee.servo.direction, 1);

  const Body& foot = model->bodies[6];
  EXPECT_TRUE(foot.is_foot);
  EXPECT_EQ(foot.shape.kind, ShapeKind::box);
  EXPECT_EQ(model->bodies[1].shape.kind, ShapeKind::capsule);
  EXPECT_EQ(model->bodies[1].shape.size, Eigen::Vector3d(0.01, 0.02, 0));
  ASSERT_EQ(model->bodies[0].extra_geoms.size(), 1u);
  EXPECT_EQ(model->bodies[0].extra_geoms[0].size, Eigen::Vector3d(0.03, 0, 0));
}

TEST(RobotModel, WorldDefaultsAndOverrides) {
  const auto model = parse(biped_document());
  EXPECT_EQ(model->world.stepper, StepperKind::quickstep);  // given
  EXPECT_DOUBLE_EQ(model->world.control_hz, World{}.control_hz);  // absent: struct default
  EXPECT_EQ(model->world.max_contacts, World{}.max_contacts);

  json document = biped_document();
  document.erase("world");
  EXPECT_EQ(parse(document)->world, World{});
}

TEST(RobotModel, VerticalExtent) {
  const auto model = parse(biped_document());
  // Head sphere top: 0.30 + 0.06 + 0.03; foot box bottom: 0.04 - 0.005.
  EXPECT_DOUBLE_EQ(model->highest_point_z(), 0.39);
  EXPECT_DOUBLE_EQ(model->lowest_point_z(), 0.035);
}

TEST(RobotModel, RoundTripThroughJsonIsExact) {
  json document = biped_document();
  // Awkward numbers and every optional feature, so the round trip is tested where it can fail.
  document["joints"][2]["axis"] = {0.3, 0.1, 0.7};  // normalized on read
  document["joints"][4]["servo"] = {{"neutral_units", 127.5}, {"rad_per_unit", 0.1 / 3},
                                    {"direction", -1},        {"max_speed", 1.0 / 7},
                                    {"stall_torque", 0},      {"gain", 19.999999999999996},
                                    {"rotor_inertia", 0}};
  document["joints"][5]["servo_overrides"] = {{"direction", -1}, {"neutral_units", 131}};
  document["joints"][5]["start_units"] = 130.25;
  document["bodies"][3]["mass"] = 0.1 + 0.2;
  document["bodies"][2]["shape"] = {{"kind", "sphere"}, {"size", {0.02, 0, 0}}};
  document["world"] = {{"gravity", -9.80665}, {"friction", 0.8},    {"control_hz", 125},
                       {"substeps", 2},       {"stepper", "dantzig"}, {"quickstep_iterations", 30},
                       {"erp", 0.3},          {"cfm", 1e-9},        {"contact_erp", 0.25},
                       {"contact_cfm", 3e-6}, {"max_contacts", 3}};
  const auto model = parse(document);
  EXPECT_NEAR(model->joints[2].axis.norm(), 1.0, 1e-15);
  EXPECT_EQ(model->joints[5].servo.neutral_units, 131.0);
  EXPECT_EQ(model->joints[5].servo.direction, -1);

  for (const int indent : {2, -1}) {
    const auto reread = parse_model(to_json(*model, indent), "");
    EXPECT_EQ(*reread, *model) << "indent " << indent;
    EXPECT_EQ(to_json(*reread, indent), to_json(*model, indent));
  }
  // Output has no servo_types: each joint carries its resolved servo.
  EXPECT_FALSE(json::parse(to_json(*model)).contains("servo_types"));
}

TEST(RobotModel, ContentHashIsStableAndSensitive) {
  const auto model = parse(biped_document());
  const std::string hash = content_hash(*model);
  EXPECT_EQ(hash.size(), 64u);
  EXPECT_EQ(hash, sha256_hex(to_json(*model, -1)));
  EXPECT_EQ(content_hash(*parse(biped_document())), hash);
  EXPECT_EQ(content_hash(*parse_model(to_json(*model), "")), hash);

  json document = biped_document();
  document["bodies"][4]["mass"] = 0.0500001;
  EXPECT_NE(content_hash(*parse(document)), hash);
}

TEST(RobotModel, EqualityComparesEveryField) {
  const auto model = parse(biped_document());
  RobotModel changed = *model;
  EXPECT_EQ(changed, *model);
  changed.joints[7].servo.gain += 1e-12;
  EXPECT_NE(changed, *model);
}

// ---- errors: one per kind, each asserting the message's path prefix ----------------

TEST(RobotModelErrors, InvalidJsonNamesSourceAndByte) {
  try {
    parse_model("{\"name\": \"x\",, }", "elvina.json");
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()).rfind("elvina.json: invalid JSON at byte 14: ", 0), 0u)
        << error.what();
  }
}

TEST(RobotModelErrors, DuplicateJsonKey) {
  std::string text = biped_document().dump();
  text.insert(1, "\"name\": \"first\", ");
  try {
    parse_model(text, "m.json");
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()).rfind("m.json: invalid JSON: duplicate key 'name'", 0), 0u)
        << error.what();
  }
}

TEST(RobotModelErrors, SourcePrefixesValidationErrors) {
  json document = biped_document();
  document["joints"][3]["axis"] = {1, 0};
  try {
    parse_model(document.dump(), "models/x.json");
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()).rfind("models/x.json: joints[3].axis: expected 3 numbers", 0), 0u)
        << error.what();
  }
}

TEST(RobotModelErrors, WrongTypes) {
  expect_error([](json& d) { d["joints"][3]["axis"] = {1, 0}; }, "joints[3].axis: expected 3 numbers");
  expect_error([](json& d) { d["joints"][3]["axis"] = {1, "0", 0}; },
               "joints[3].axis: expected 3 numbers");
  expect_error([](json& d) { d["bodies"][1]["mass"] = "heavy"; }, "bodies[1].mass: expected a number");
  expect_error([](json& d) { d["bodies"][1]["foot"] = 1; }, "bodies[1].foot: expected true or false");
  expect_error([](json& d) { d["name"] = 7; }, "name: expected a string");
  expect_error([](json& d) { d["bodies"] = json::object(); }, "bodies: expected an array");
  expect_error([](json& d) { d["joints"][0] = "hip"; }, "joints[0]: expected an object");
  expect_error([](json& d) { d["world"]["substeps"] = 1.5; }, "world.substeps: expected an integer");
  expect_error([](json& d) { d["joints"][2]["servo"] = 3; },
               "joints[2].servo: expected a servo_types name or a servo object");
  EXPECT_EQ(error_of(json::array()).rfind("(top level): expected an object", 0), 0u);
}

TEST(RobotModelErrors, MissingRequiredFields) {
  expect_error([](json& d) { d["bodies"][2].erase("mass"); }, "bodies[2].mass: missing");
  expect_error([](json& d) { d["joints"][0].erase("limits"); }, "joints[0].limits: missing");
  expect_error([](json& d) { d.erase("head"); }, "head: missing");
  expect_error([](json& d) { d.erase("torso"); }, "torso: missing");
  expect_error([](json& d) { d["servo_types"]["leg"].erase("gain"); }, "servo_types.leg.gain: missing");
}

TEST(RobotModelErrors, NonPositiveMass) {
  expect_error([](json& d) { d["bodies"][2]["mass"] = -0.1; }, "bodies[2].mass: must be > 0, got -0.1");
  expect_error([](json& d) { d["bodies"][2]["mass"] = 0; }, "bodies[2].mass: must be > 0, got 0");
}

TEST(RobotModelErrors, NonPositiveSizes) {
  expect_error([](json& d) { d["bodies"][0]["shape"]["size"][1] = 0; },
               "bodies[0].shape.size[1]: must be > 0, got 0");
  expect_error([](json& d) { d["bodies"][1]["shape"]["size"] = {0.01, -0.02}; },
               "bodies[1].shape.size[1]: must be > 0, got -0.02");
  expect_error([](json& d) { d["bodies"][0]["extra_geoms"][0]["size"] = {-0.03}; },
               "bodies[0].extra_geoms[0].size[0]: must be > 0, got -0.03");
  expect_error([](json& d) { d["bodies"][1]["shape"]["size"] = {0.01}; },
               "bodies[1].shape.size: expected 2 numbers [radius, length]");
  expect_error([](json& d) { d["bodies"][0]["extra_geoms"][0]["size"] = {0.03, 0.01, 0}; },
               "bodies[0].extra_geoms[0].size[1]: padding must be 0, got 0.01");
  expect_error([](json& d) { d["bodies"][1]["shape"]["kind"] = "cylinder"; },
               "bodies[1].shape.kind: expected \"box\", \"capsule\" or \"sphere\", got 'cylinder'");
}

TEST(RobotModelErrors, UnknownBodyNamedByJoint) {
  expect_error([](json& d) { d["joints"][4]["parent"] = "thihg_l"; },
               "joints[4].parent: unknown body 'thihg_l'");
  expect_error([](json& d) { d["joints"][4]["child"] = "nope"; }, "joints[4].child: unknown body 'nope'");
}

TEST(RobotModelErrors, ParentEqualsChild) {
  expect_error([](json& d) { d["joints"][1]["child"] = "hip_yaw_l"; },
               "joints[1].child: same body as parent 'hip_yaw_l'");
}

TEST(RobotModelErrors, DuplicateNames) {
  expect_error([](json& d) { d["bodies"][7]["name"] = "hip_yaw_l"; },
               "bodies[7].name: duplicate body name 'hip_yaw_l' (also bodies[1])");
  expect_error([](json& d) { d["joints"][6]["name"] = "hip_yaw_l"; },
               "joints[6].name: duplicate joint name 'hip_yaw_l' (also joints[0])");
}

TEST(RobotModelErrors, ZeroLengthAxis) {
  expect_error([](json& d) { d["joints"][5]["axis"] = {0, 0, 0}; }, "joints[5].axis: zero length");
}

TEST(RobotModelErrors, BadLimits) {
  expect_error([](json& d) { d["joints"][3]["limits"] = {0.5, 0.5}; },
               "joints[3].limits: lower limit 0.5 must be < upper limit 0.5");
  expect_error([](json& d) { d["joints"][3]["limits"] = {0.5, -0.5}; },
               "joints[3].limits: lower limit 0.5 must be < upper limit -0.5");
  expect_error([](json& d) { d["joints"][3]["limits"] = {-1, 3.5}; },
               "joints[3].limits[1]: must be within [-pi, pi] rad, got 3.5");
  expect_error([](json& d) { d["joints"][3]["limits"] = {-4, 1}; },
               "joints[3].limits[0]: must be within [-pi, pi] rad, got -4");
  expect_error([](json& d) { d["joints"][3]["limits"] = {-1}; }, "joints[3].limits: expected 2 numbers");
}

TEST(RobotModelErrors, BadStartUnits) {
  expect_error([](json& d) { d["joints"][2]["start_units"] = 256; },
               "joints[2].start_units: must be in [0, 255], got 256");
  expect_error([](json& d) { d["joints"][2]["start_units"] = -1; },
               "joints[2].start_units: must be in [0, 255], got -1");
  // 200 units = (200 - 128) * 0.0123 = 0.8856 rad, outside [-0.5, 0.5].
  expect_error(
      [](json& d) {
        d["joints"][2]["limits"] = {-0.5, 0.5};
        d["joints"][2]["start_units"] = 200;
      },
      "joints[2].start_units: angle 0.8856");
}

TEST(RobotModelErrors, ServoNumbersOutOfRange) {
  expect_error([](json& d) { d["servo_types"]["leg"]["rad_per_unit"] = 0; },
               "servo_types.leg.rad_per_unit: must be > 0, got 0");
  expect_error([](json& d) { d["servo_types"]["leg"]["direction"] = 2; },
               "servo_types.leg.direction: must be 1 or -1, got 2");
  expect_error([](json& d) { d["servo_types"]["leg"]["max_speed"] = -5.2; },
               "servo_types.leg.max_speed: must be > 0, got -5.2");
  expect_error([](json& d) { d["servo_types"]["leg"]["stall_torque"] = -0.1; },
               "servo_types.leg.stall_torque: must be >= 0, got -0.1");
  expect_error([](json& d) { d["servo_types"]["leg"]["gain"] = 0; },
               "servo_types.leg.gain: must be > 0, got 0");
  expect_error([](json& d) { d["servo_types"]["leg"]["rotor_inertia"] = -1e-4; },
               "servo_types.leg.rotor_inertia: must be >= 0, got -0.0001");
  expect_error([](json& d) { d["servo_types"]["leg"]["neutral_units"] = 300; },
               "servo_types.leg.neutral_units: must be in [0, 255], got 300");
  expect_error([](json& d) { d["servo_types"]["leg"]["direction"] = 18446744073709551615ULL; },
               "servo_types.leg.direction: must be 1 or -1, got 18446744073709551615");
  expect_error([](json& d) { d["servo_types"]["leg"]["direction"] = -1.0; },
               "servo_types.leg.direction: must be 1 or -1, got -1.0");
  expect_error([](json& d) { d["joints"][8]["servo_overrides"] = {{"direction", 0}}; },
               "joints[8].servo_overrides.direction: must be 1 or -1, got 0");
  expect_error(
      [](json& d) {
        json inline_servo = d["servo_types"]["leg"];
        inline_servo["gain"] = -3;
        d["joints"][9]["servo"] = inline_servo;
      },
      "joints[9].servo.gain: must be > 0, got -3");
}

TEST(RobotModelErrors, UnknownServoType) {
  expect_error([](json& d) { d["joints"][10]["servo"] = "lge"; }, "joints[10].servo: unknown servo type 'lge'");
}

TEST(RobotModelErrors, JointCount) {
  expect_error([](json& d) { d["joints"].erase(11); }, "joints: expected 12 joints, got 11");
  expect_error([](json& d) { d["joints"].push_back(d["joints"][0]); }, "joints: expected 12 joints, got 13");
}

TEST(RobotModelErrors, JointsMustFormATree) {
  // A body that is the child of two joints.
  expect_error([](json& d) { d["joints"][6]["child"] = "hip_yaw_l"; },
               "joints[6].child: body 'hip_yaw_l' is already the child of joints[0] ('hip_yaw_l')");
  // Two roots: an extra body that no joint moves.
  expect_error(
      [](json& d) {
        json loose = d["bodies"][1];
        loose["name"] = "loose";
        d["bodies"].push_back(loose);
      },
      "bodies: expected exactly one root body (the child of no joint), got 2: 'torso', 'loose'");
  // A cycle off to the side: the right leg's first link hangs from its own last link,
  // so the right leg is unreachable and the torso has only the left leg.
  expect_error([](json& d) { d["joints"][6]["parent"] = "foot_r"; },
               "joints[6].child: body 'hip_yaw_r' is on a cycle, not connected to the root 'torso'");
  // A cycle through every body: no root at all.
  expect_error(
      [](json& d) {
        d["bodies"].erase(0);
        d["joints"][0]["parent"] = "foot_r";
        d["joints"][6]["parent"] = "foot_l";
        d["head"]["body"] = "hip_yaw_l";
        d["torso"] = "hip_yaw_l";
      },
      "joints: no root body");
}

TEST(RobotModelErrors, UnknownKeysAnywhere) {
  expect_error([](json& d) { d["nmae"] = "x"; }, "nmae: unknown key");
  expect_error([](json& d) { d["world"]["gravty"] = -9.81; }, "world.gravty: unknown key");
  expect_error([](json& d) { d["bodies"][3]["masss"] = 1; }, "bodies[3].masss: unknown key");
  expect_error([](json& d) { d["bodies"][3]["shape"]["ofset"] = {0, 0, 0}; },
               "bodies[3].shape.ofset: unknown key");
  expect_error([](json& d) { d["joints"][1]["axes"] = {1, 0, 0}; }, "joints[1].axes: unknown key");
  expect_error([](json& d) { d["joints"][1]["servo_overrides"] = {{"gian", 3}}; },
               "joints[1].servo_overrides.gian: unknown key");
  expect_error([](json& d) { d["servo_types"]["leg"]["torque"] = 1; }, "servo_types.leg.torque: unknown key");
  expect_error([](json& d) { d["head"]["ofset"] = {0, 0, 0}; }, "head.ofset: unknown key");
}

TEST(RobotModelErrors, HeadAndTorsoBodiesMustExist) {
  expect_error([](json& d) { d["head"]["body"] = "skull"; }, "head.body: unknown body 'skull'");
  expect_error([](json& d) { d["torso"] = "chest"; }, "torso: unknown body 'chest'");
}

TEST(RobotModelErrors, WorldValuesInRange) {
  expect_error([](json& d) { d["world"]["control_hz"] = 0; }, "world.control_hz: must be > 0, got 0");
  expect_error([](json& d) { d["world"]["substeps"] = 0; }, "world.substeps: must be in 1..1000000, got 0");
  expect_error([](json& d) { d["world"]["friction"] = -0.5; }, "world.friction: must be >= 0, got -0.5");
  expect_error([](json& d) { d["world"]["max_contacts"] = 0; }, "world.max_contacts: must be in 1..16, got 0");
  expect_error([](json& d) { d["world"]["max_contacts"] = 17; }, "world.max_contacts: must be in 1..16, got 17");
  expect_error([](json& d) { d["world"]["max_contacts"] = 18446744073709551615ULL; },
               "world.max_contacts: must be in 1..16, got 18446744073709551615");
  expect_error([](json& d) { d["world"]["stepper"] = "pgs"; },
               "world.stepper: expected \"dantzig\" or \"quickstep\", got 'pgs'");
  expect_error([](json& d) { d["world"]["erp"] = 1.5; }, "world.erp: must be in [0, 1], got 1.5");
  expect_error([](json& d) { d["world"]["contact_cfm"] = -1e-5; }, "world.contact_cfm: must be >= 0, got -1e-05");
}

TEST(RobotModelErrors, NonFiniteNumber) {
  std::string text = biped_document().dump();
  const std::string mass = "\"mass\":0.5";
  text.replace(text.find(mass), mass.size(), "\"mass\":1e999");
  try {
    parse_model(text, "");
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()).rfind("invalid JSON: number overflow parsing '1e999'", 0), 0u)
        << error.what();
  }
}

// ---- files ---------------------------------------------------------------------------

// A per-process name, so test runs from several build directories do not collide.
std::filesystem::path temp_file(const std::string& purpose) {
  return std::filesystem::temp_directory_path() /
         ("regait_model_test_" + purpose + "_" + std::to_string(::getpid()) + ".json");
}

TEST(RobotModelFile, MissingFileNamesThePath) {
  const std::string path = "/nonexistent/regait/models/x.json";
  try {
    load_model_file(path);
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()), path + ": cannot open: No such file or directory");
  }
}

TEST(RobotModelFile, DirectoryIsUnreadable) {
  const std::string path = std::filesystem::temp_directory_path().string();
  try {
    load_model_file(path);
    FAIL() << "expected ModelError";
  } catch (const ModelError& error) {
    EXPECT_EQ(std::string(error.what()).rfind(path + ": cannot read: ", 0), 0u) << error.what();
  }
}

TEST(RobotModelFile, ErrorsArePrefixedWithThePath) {
  json document = biped_document();
  document["joints"][3]["axis"] = {1, 0};
  const auto path = temp_file("bad_axis");
  std::ofstream(path) << document.dump(2);
  const std::string expected = path.string() + ": joints[3].axis: expected 3 numbers";
  std::string message;
  try {
    load_model_file(path.string());
  } catch (const ModelError& error) {
    message = error.what();
  }
  std::filesystem::remove(path);
  EXPECT_EQ(message.substr(0, expected.size()), expected) << message;
}

TEST(RobotModelFile, LoadsAWrittenModel) {
  const auto model = parse(biped_document());
  const auto path = temp_file("roundtrip");
  std::ofstream(path) << to_json(*model);
  const auto loaded = load_model_file(path.string());
  std::filesystem::remove(path);
  EXPECT_EQ(*loaded, *model);
}

// The shipped robot, models/elvina.json: proportions of the paper's Elvina.
TEST(ElvinaModel, LoadsWithThePapersProportions) {
  const std::string path = std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not written yet";
  const auto model = load_model_file(path);
  EXPECT_EQ(model->bodies.size(), 13u);
  EXPECT_EQ(model->joints.size(), 12u);
  EXPECT_GE(model->total_mass(), 1.40);  // kg
  EXPECT_LE(model->total_mass(), 1.60);
  const double height = model->highest_point_z() - model->lowest_point_z();  // m
  EXPECT_GE(height, 0.26);
  EXPECT_LE(height, 0.30);
  EXPECT_EQ(*parse_model(to_json(*model), ""), *model);
}

}  // namespace
}  // namespace regait::models
