#include "daemon/detector.hpp"

#include <gtest/gtest.h>

#include <iostream>

#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon_test::Walk;

std::string describe(const Walk& w, const std::vector<daemon::DetectorEvent>& events) {
  std::string out;
  for (const auto& e : events)
    out += std::string(e.type == daemon::DetectorEvent::Type::diagnosed ? "+" : "-") +
           models::to_string(w.detector.fault_of(e)) + " " + w.detector.evidence_json(e) + "\n";
  return out;
}

TEST(Detector, HealthyWalkingForTenSimulatedMinutesGivesNoDiagnosis) {
  Walk w;
  const auto events = w.run(125 * 600);
  EXPECT_TRUE(events.empty()) << describe(w, events);
  EXPECT_GT(w.detector.judgements(), 2900u);
  EXPECT_GT(w.sim->truth().forward_m, 5.0) << "the gait walked";
}

struct Case {
  const char* fault;
  const char* expect_target;
  models::FaultKind kind;
};

class DetectsInjectedFault : public ::testing::TestWithParam<Case> {};

TEST_P(DetectsInjectedFault, NamesTheJointAndKind) {
  const Case& c = GetParam();
  Walk w;
  ASSERT_TRUE(w.run(125 * 10).empty());
  w.sim->inject(models::FaultSet::parse(c.fault));
  const auto events = w.run(125 * 10);
  ASSERT_FALSE(events.empty()) << c.fault << ": nothing diagnosed";
  const auto& first = events.front();
  EXPECT_EQ(first.type, daemon::DetectorEvent::Type::diagnosed);
  const models::Fault f = w.detector.fault_of(first);
  EXPECT_EQ(f.target, c.expect_target) << describe(w, events);
  EXPECT_EQ(f.kind, c.kind) << describe(w, events);
  EXPECT_GE(first.confidence, 0.5);
  std::cerr << c.fault << " -> " << describe(w, events);
}

INSTANTIATE_TEST_SUITE_P(
    EachKindThreeJoints, DetectsInjectedFault,
    ::testing::Values(Case{"knee_l:locked", "knee_l", models::FaultKind::locked},
                      Case{"hip_pitch_r:locked", "hip_pitch_r", models::FaultKind::locked},
                      Case{"ankle_pitch_l:locked", "ankle_pitch_l", models::FaultKind::locked},
                      Case{"knee_r:limp", "knee_r", models::FaultKind::limp},
                      Case{"hip_pitch_l:limp", "hip_pitch_l", models::FaultKind::limp},
                      Case{"ankle_roll_r:limp", "ankle_roll_r", models::FaultKind::limp},
                      Case{"knee_l:weak@0.2", "knee_l", models::FaultKind::weak},
                      Case{"hip_roll_r:weak@0.2", "hip_roll_r", models::FaultKind::weak},
                      Case{"ankle_pitch_r:weak@0.3", "ankle_pitch_r", models::FaultKind::weak},
                      Case{"hip_pitch_l:weak@0.2", "hip_pitch_l", models::FaultKind::weak},
                      Case{"ankle_roll_l:weak@0.2", "ankle_roll_l", models::FaultKind::weak},
                      Case{"knee_l.position:sensor_dead", "knee_l.position", models::FaultKind::sensor_dead},
                      Case{"hip_roll_l.load:sensor_dead", "hip_roll_l.load", models::FaultKind::sensor_dead},
                      Case{"ankle_pitch_r.temperature:sensor_dead", "ankle_pitch_r.temperature",
                           models::FaultKind::sensor_dead},
                      Case{"knee_r.position:sensor_noise@4", "knee_r.position", models::FaultKind::sensor_noise},
                      Case{"hip_pitch_l.position:sensor_noise@4", "hip_pitch_l.position",
                           models::FaultKind::sensor_noise},
                      Case{"ankle_roll_l.position:sensor_noise@4", "ankle_roll_l.position",
                           models::FaultKind::sensor_noise}));

}  // namespace
