// Recovery end to end: the daemon's machinery in process (SimHal, loop, detector,
// supervisor, a real archive), the evolution child a real `regait evolve` process, at
// 8x robot time. And the binary: `regait daemon` stops cleanly on SIGTERM.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "daemon/api_facade.hpp"
#include "daemon/odometry.hpp"
#include "daemon/repertoire.hpp"
#include "daemon/repertoire_file.hpp"
#include "daemon/supervisor.hpp"
#include "evolution/mirror_image.hpp"
#include "hal/sim_hal.hpp"
#include "models/faults.hpp"
#include "sim/run_config.hpp"
#include "sim/sim_version.hpp"
#include "tests/common/deadline.hpp"
#include "tests/daemon/daemon_process.hpp"
#include "tests/daemon/walk_harness.hpp"
#include "web/metrics.hpp"

namespace {

using namespace regait;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-daemon-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Knee_l swings 16 units to and fro every transition; the left shoulder stays raised by
// 16 units (r22 = r10 / r10 = 1 is the constant the swing needs).
evolution::Genome knee_swinger() { return evolution::parse_genome("10, 10, 4, 22,\n22, 2, 2, 14,\n"); }

using test_support::wait_until;

// The daemon's machinery in process, as `regait daemon` builds it: a real archive in
// `dir`, the SimHal, the detector and the robot's own odometry observing the control loop
// (the daemon's observer chain), the loop at 8x robot time (not real-time). A supervisor
// measures the robot's progress only once it is given the odometry (set_odometry).
struct Machinery {
  explicit Machinery(const fs::path& dir, daemon::DetectorConfig detect = {})
      : archive((dir / "archive.db").string()),
        hw(make_sim(sim)),
        detector(model, detect),
        odometry(model),
        observers{&detector, &odometry},
        loop(hw, &observers, fast(), sim::start_pose(*model)) {}

  static std::unique_ptr<hal::Backend> make_sim(hal::SimHal*& sim) {
    auto backend = std::make_unique<hal::SimHal>(daemon_test::elvina());
    sim = backend.get();
    return backend;
  }
  static daemon::LoopConfig fast() {
    daemon::LoopConfig c;
    c.time_scale = 8;
    c.realtime = false;
    return c;
  }
  daemon::RecoveryConfig recovery(const fs::path& dir) const {
    daemon::RecoveryConfig rc;
    rc.regait_binary = REGAIT_BINARY;
    rc.work_dir = (dir / "recovery").string();
    return rc;
  }

  std::shared_ptr<const models::RobotModel> model = daemon_test::elvina();
  storage::Archive archive;
  hal::SimHal* sim = nullptr;
  hal::HardwareComponent hw;
  daemon::Detector detector;
  daemon::Odometry odometry;
  daemon::ObserverChain observers;
  daemon::ControlLoop loop;
};

TEST(Recovery, LockedKneeIsDiagnosedRecoveredAndAKilledChildRestarted) {
  const fs::path dir = scratch("recovery");
  // Only the joint kinds that are not weak: the knee swinger on a locked knee, and the
  // genomes evolved for it, strain the other servos and tilt the robot, and a second
  // diagnosis (seen: hip_roll_r weak, on a loaded machine) starts a new recovery in the
  // middle of the child-kill check below. Diagnosing those is the detector tests' job.
  daemon::DetectorConfig detect;
  detect.weak_saturated_fraction = 2.0;  // never
  detect.detect_offset = false;
  Machinery m(dir, detect);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = m;
  const evolution::JointUnits stand = sim::start_pose(*model);
  daemon::RecoveryConfig rc = m.recovery(dir);
  rc.budget_minutes = 0.4;
  rc.margin = 0.0;
  rc.population = 32;
  rc.restart_backoff_s = 0.2;
  rc.hang_timeout_s = 30;
  rc.child_nice = daemon_test::own_nice();  // a nice-19 child may not run for minutes on a loaded machine
  // The knee swinger moves one knee: no mirror (it would swing both), no flat feet (the
  // ankle would follow), its registers in 24-unit steps (a 24-unit swing).
  sim::EvaluationConfig evaluation;
  evaluation.controller.mirror = false;
  evaluation.controller.flat_feet = false;
  evaluation.controller.units_per_register = 24;
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, rc);

  supervisor.deploy_intact(knee_swinger());
  ASSERT_EQ(supervisor.counters().running_genome, evolution::content_hash(knee_swinger()));
  loop.start();
  supervisor.start();
  ASSERT_TRUE(wait_until([&] { return loop.status().ticks > 125 * 4; }, 30s));

  const auto locked = models::FaultSet::parse("knee_l:locked");
  supervisor.inject(locked);
  // The diagnosis comes from frames: within robot seconds of the loop's own tick counter,
  // however loaded the machine (it ticks slower then); the child's start is the
  // supervisor's work (evaluations, a fork), bounded by the clock.
  const auto ticks = [&] { return loop.status().ticks; };
  ASSERT_TRUE(test_support::wait_until_within([&] { return supervisor.counters().diagnoses > 0; }, ticks,
                                              ticks() + 125 * 60, 120s))
      << "no diagnosis within 60 robot seconds";
  ASSERT_TRUE(wait_until([&] { return supervisor.counters().child_pid.has_value(); }, 60s)) << "no recovery child";
  const auto before = supervisor.counters();
  EXPECT_NE(before.condition.find("knee_l:locked"), std::string::npos) << before.condition;

  // the child dies mid-run: noticed, logged, restarted; the loop goes on
  std::this_thread::sleep_for(1500ms);
  const std::optional<pid_t> running_child = supervisor.counters().child_pid;
  ASSERT_TRUE(running_child.has_value()) << "no evolution child 1.5 s into the recovery";
  const pid_t first_child = *running_child;
  const auto ticks_at_kill = loop.status().ticks;
  ASSERT_EQ(::kill(first_child, SIGKILL), 0);
  ASSERT_TRUE(wait_until([&] { return supervisor.counters().child_restarts >= 1; }, 20s)) << "child not restarted";
  EXPECT_EQ(supervisor.counters().child_failures, 1);
  EXPECT_NE(supervisor.counters().child_pid, std::optional<pid_t>(first_child));

  // the recovery runs out its budget (0.4 min for all attempts). A later diagnosis may
  // start another recovery right after: wait until none has run for a second.
  const auto no_recovery = [&] {
    const auto c = supervisor.counters();
    return !c.recover_run.has_value() && !c.child_pid.has_value();
  };
  ASSERT_TRUE(wait_until(
      [&] { return no_recovery() && wait_until([&] { return !no_recovery(); }, 1s) == false; }, 120s))
      << "recovery did not end";
  // the loop kept ticking (how fast depends on the machine's load: not asserted)
  EXPECT_GT(loop.status().ticks, ticks_at_kill + 125) << "the loop stopped";
  const auto after = supervisor.counters();
  supervisor.stop();
  loop.stop();
  EXPECT_EQ(loop.status().mode, daemon::LoopMode::stopped);
  EXPECT_EQ(loop.last_command().targets[2], evolution::to_servo_units(stand[2])) << "ends in the fallback pose";

  // the archive: the diagnosis and the injection in fault_events, a recover run
  bool detected = false, injected = false;
  for (const auto& e : archive.fault_events()) {
    if (e.joint_or_sensor == "knee_l" && e.kind == "locked") (e.source == "detected" ? detected : injected) = true;
  }
  EXPECT_TRUE(detected);
  EXPECT_TRUE(injected);
  bool recover_run = false;
  for (const auto& r : archive.runs()) recover_run |= r.kind == storage::RunKind::recover;
  EXPECT_TRUE(recover_run);

  // Deployments after the fault, in order. Each genome deployed on the diagnosed body is
  // archived, and its outcome there is the one the supervisor deployed it on: the same
  // evaluation, bit for bit. Which candidate wins is not asserted from predictions: the
  // supervisor weighs a candidate against the running genome as the robot walked it
  // (as_observed; RecoveryPolicy tests), and how the robot walked depends on the machine's
  // load. Whether a 0.4-minute, 32-member evolution finds a better genome is up to
  // evolution; the distances are printed.
  const models::FaultSet condition = models::FaultSet::parse(after.condition);
  evolution::Outcome replaced = supervisor.evaluate(knee_swinger(), condition);
  std::vector<storage::Deployment> deployments = archive.deployments();
  std::sort(deployments.begin(), deployments.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
  int recovery_deployments = 0;
  for (const auto& d : deployments) {
    if (d.reason.find("fault " + after.condition + ":") == std::string::npos) continue;
    ++recovery_deployments;
    const auto g = evolution::parse_genome(archive.genome(d.genome_hash).text);
    const auto o = supervisor.evaluate(g, condition);
    ASSERT_TRUE(d.fitness_after.has_value()) << d.reason;
    EXPECT_EQ(o.fitness, *d.fitness_after) << d.reason << ": deployed on another outcome than its evaluation";
    std::cerr << "deployment " << d.genome_hash.substr(0, 12) << " (" << d.reason << "): distance on "
              << after.condition << " " << replaced.distance_m << " m (fell " << replaced.fell << ") -> "
              << o.distance_m << " m (fell " << o.fell << ")\n";
    replaced = o;
  }
  std::cerr << "recovery deployments: " << recovery_deployments << ", verified improvements " << after.verified
            << ", child starts " << after.child_starts << "\n";
  EXPECT_GT(after.verified, 0) << "the child reported no improvement to check";
  EXPECT_EQ(archive.check(), "ok");
}

// A walker the archive knows only for the other side: the walker evolved for knee_l locked
// at 98-101 (tests/daemon/data/knee_l_locked_walker.genome, 0.896 m at 98), archived on
// knee_l:locked@98 alone. With knee_r locked at 100 the shipped walker falls; the supervisor
// takes the archived walker's mirror image (0.84 m on that body) among its candidates.
// A genome's outcome on `faults` (a canonical string, "" the intact body), archived.
evolution::Outcome archive_outcome(storage::Archive& archive, const std::shared_ptr<const models::RobotModel>& model,
                     const sim::EvaluationConfig& evaluation, const evolution::Genome& genome,
                     const std::string& faults) {
  const auto body = std::make_shared<const models::RobotModel>(models::apply(*model, models::FaultSet::parse(faults)));
  const evolution::Outcome o = sim::SimEvaluator(body, evaluation).evaluate(genome);
  storage::GenomeRecord g;
  g.hash = evolution::content_hash(genome);
  g.text = evolution::to_text(genome);
  g.length = static_cast<int>(genome.size());
  storage::ConditionEvaluation e{models::intact_content_hash(*model), model->name, faults, g.hash,
                                 std::string(sim::sim_version()), daemon::to_numbers(o)};
  archive.write_condition_evaluations(std::span(&g, 1), std::span(&e, 1));
  return o;
}

// The intact body's genome comes from what the archive holds for the intact body: a
// walker archived only for a damaged body near it (a repertoire's specialist for a weak
// hip) is not run on the intact robot, however far it walks there.
TEST(Recovery, TheIntactBodyRunsWhatIsArchivedForItNotANearbyConditionsSpecialist) {
  const fs::path dir = scratch("intact-choice");
  Machinery m(dir);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = m;
  const sim::EvaluationConfig evaluation = sim::run_preset("default").evaluation;
  const evolution::Genome& walker = daemon_test::walker().genome;      // 0.96 m intact
  const evolution::Genome& edge = daemon_test::edge_walker().genome;  // 0.52 m intact
  archive_outcome(archive, model, evaluation, walker, "hip_pitch_l:weak@0.9");
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, m.recovery(dir));
  supervisor.deploy_intact(edge);
  EXPECT_EQ(supervisor.counters().running_genome, evolution::content_hash(edge));
  archive_outcome(archive, model, evaluation, walker, "");
  supervisor.deploy_intact(edge);
  EXPECT_EQ(supervisor.counters().running_genome, evolution::content_hash(walker)) << "archived for the intact body";
  EXPECT_EQ(archive.check(), "ok");
}

TEST(Recovery, TheOtherSidesArchivedWalkerIsTriedInItsMirrorImage) {
  const fs::path dir = scratch("mirror");
  daemon::DetectorConfig detect;
  detect.weak_saturated_fraction = 2.0;  // a lock is the point here, not the strain it causes
  detect.detect_offset = false;
  Machinery m(dir, detect);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = m;
  const sim::EvaluationConfig evaluation = sim::run_preset("default").evaluation;
  const evolution::Genome walker =
      evolution::load_genome_file(REGAIT_SOURCE_DIR "/tests/daemon/data/knee_l_locked_walker.genome");
  const auto image = evolution::mirror_image(walker, sim::joint_layout(*model));
  ASSERT_TRUE(image);
  ASSERT_FALSE(archive_outcome(archive, model, evaluation, walker, "knee_l:locked@98").fell);
  daemon::RecoveryConfig rc = m.recovery(dir);
  rc.budget_minutes = 0.1;
  rc.population = 16;
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, rc);
  supervisor.deploy_intact(daemon_test::walker().genome);
  loop.start();
  supervisor.start();
  ASSERT_TRUE(wait_until([&] { return loop.status().ticks > 125 * 4; }, 30s));
  supervisor.inject(models::FaultSet::parse("knee_r:locked@100"));
  const auto ticks = [&] { return loop.status().ticks; };
  ASSERT_TRUE(test_support::wait_until_within([&] { return supervisor.counters().diagnoses > 0; }, ticks,
                                              ticks() + 125 * 60, 120s))
      << "no diagnosis within 60 robot seconds";
  const std::string image_hash = evolution::content_hash(*image);
  const auto deployed_image = [&] {
    for (const auto& d : archive.deployments())
      if (d.genome_hash == image_hash) return true;
    return false;
  };
  EXPECT_TRUE(wait_until(deployed_image, 60s)) << "the mirror image was not deployed";
  supervisor.stop();
  loop.stop();
  EXPECT_EQ(archive.check(), "ok");
}

// A weak servo's torque factor: the detector's estimate (from the share of ticks at the
// limit) is coarse; the supervisor calibrates it by simulating the running controller at
// each factor and matching the servo's mean load. Measured with the walker: hip_pitch_r
// at 0.5 was estimated 0.8, knee_l at 0.3 0.2 or 0.3; calibrated, both within 0.1.
// A calibration error of 20 units on the left knee makes the walker fall; while the robot
// is down the supervisor measures its stance (daemon/offset_probe.hpp), corrects the servo
// in the HAL, records what it found as a diagnosis, and the walker walks on. The operator's
// clearing of the fault (the servo repaired) takes the correction back.
// The machinery with a supervisor that probes (its HAL set), the walker running for
// `walk_s` robot seconds before the test goes on; stopped on every way out.
struct RigOptions {
  int walk_s = 5;
  daemon::DetectorConfig detect;
  bool odometry = false;            // the supervisor measures the robot's progress (the falls-and-stalls trials)
  const char* repertoire_file = nullptr;  // imported into the archive before the start
  bool repertoire = true;           // RecoveryConfig::repertoire
};

struct ProbingRig : Machinery {
  ProbingRig(const fs::path& dir, const RigOptions& options)
      : Machinery(dir, options.detect),
        supervisor(model, archive, loop, detector, sim, sim::run_preset("default").evaluation, config(dir, options)) {
    if (options.repertoire_file) daemon::import_repertoire_file(archive, *model, options.repertoire_file);
    if (options.odometry) supervisor.set_odometry(&odometry);
    supervisor.set_hardware(&hw, sim, options.odometry ? &odometry : nullptr);
    supervisor.deploy_intact(daemon_test::walker().genome);
    loop.start();
    supervisor.start();
    walked = wait_until([&] { return ticks() > 125u * options.walk_s; }, 30s);
  }
  ~ProbingRig() { stop(); }
  void stop() {
    supervisor.stop();
    loop.stop();
  }
  daemon::RecoveryConfig config(const fs::path& dir, const RigOptions& options) const {
    daemon::RecoveryConfig rc = recovery(dir);
    rc.budget_minutes = 0.2;
    rc.population = 32;
    rc.child_nice = daemon_test::own_nice();
    rc.repertoire = options.repertoire;
    return rc;
  }
  std::uint64_t ticks() const { return loop.status().ticks; }

  daemon::Supervisor supervisor;
  bool walked = false;
};

TEST(Recovery, AnOffsetServoIsFoundAfterTheFallCorrectedInTheHalAndTheWalkerWalksOn) {
  const fs::path dir = scratch("offset-probe");
  ProbingRig rig(dir, {});
  ASSERT_TRUE(rig.walked);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = static_cast<Machinery&>(rig);
  daemon::Supervisor& supervisor = rig.supervisor;
  const auto ticks = [&] { return rig.ticks(); };

  const int knee = model->joint_index("knee_l");
  supervisor.inject(models::FaultSet::parse("knee_l:offset@20"));
  ASSERT_TRUE(test_support::wait_until_within([&] { return supervisor.counters().calibrations > 0; }, ticks,
                                              ticks() + 125 * 60, 120s))
      << "no calibration within 60 robot seconds (falls: " << loop.status().falls
      << ", probes: " << supervisor.counters().probes << ")";
  const auto c = supervisor.counters();
  EXPECT_EQ(c.calibration, (std::map<std::string, int>{{"knee_l", 20}}));
  EXPECT_EQ(hw.correction(knee), 20);
  bool recorded = false;
  for (const auto& e : archive.fault_events())
    if (e.source == "detected" && e.joint_or_sensor == "knee_l" && e.kind == "offset" && !e.cleared_at)
      recorded = nlohmann::json::parse(e.params_json).at(0).get<double>() == 20 && e.evidence_json &&
                 e.evidence_json->find("offset probe") != std::string::npos;
  EXPECT_TRUE(recorded) << "the finding is a diagnosis in fault_events";
  daemon::ApiFacade api(model, supervisor, loop, sim, archive);  // what /api/status and /metrics say
  const nlohmann::json status = api.status();
  EXPECT_EQ(status["calibration"], nlohmann::json({{"knee_l", 20}})) << status.dump();
  EXPECT_GE(status["offset_probe"]["probes"].get<int>(), 1);
  EXPECT_EQ(status["offset_probe"]["calibrations"], 1);
  const std::string metrics = web::render_metrics(api.metrics(), {});
  EXPECT_NE(metrics.find("regait_calibration_units{joint=\"knee_l\"} 20"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("regait_calibrations_total 1"), std::string::npos);

  // corrected, the robot walks on: the SimHal's ground truth over 20 robot seconds, once it
  // runs the walker again (from the stand pose, after the probe)
  ASSERT_TRUE(wait_until([&] { return loop.status().mode == daemon::LoopMode::running; }, 30s));
  const double from_m = sim->truth().forward_m;
  const auto from_ticks = ticks();
  ASSERT_TRUE(test_support::wait_until_within([&] { return ticks() >= from_ticks + 125 * 20; }, ticks,
                                              from_ticks + 125 * 20, 60s));
  EXPECT_GT(sim->truth().forward_m - from_m, 0.5) << "the walker walks on the corrected knee";
  EXPECT_EQ(supervisor.counters().running_genome, daemon_test::walker().hash);

  supervisor.clear_injected(models::FaultSet::parse("knee_l:offset@20"));
  EXPECT_TRUE(wait_until([&] { return supervisor.counters().calibration.empty() && hw.correction(knee) == 0; }, 10s))
      << "the servo repaired: no correction";
  EXPECT_EQ(api.status()["calibration"], nlohmann::json::object());
  supervisor.stop();
  loop.stop();
  EXPECT_EQ(archive.check(), "ok");
}

// The detector names an offset from the torso's tilt walking, which other faults show too
// and which is the same for any joint of a leg chain: ankle_roll_l:offset@20 is first
// diagnosed ankle_roll_r:offset@-9 (the other side), hip_pitch_l:weak@0.6
// ankle_pitch_l:offset@5, each while the walker walks on. Believed, each made a body the
// robot does not have. The probe checks them first, standing: a stance no offset explains
// dismisses them; the real error is found once the robot has fallen on it.
struct Suspicion {
  const char* fault;
  const char* calibrated;  // the joint the probe corrects ("": none)
};

void PrintTo(const Suspicion& s, std::ostream* os) { *os << s.fault; }

class SuspectedOffset : public ::testing::TestWithParam<Suspicion> {};

TEST_P(SuspectedOffset, IsCheckedByTheProbeBeforeItIsBelieved) {
  const Suspicion& p = GetParam();
  const fs::path dir = scratch(std::string("offset-suspected-") + p.calibrated);
  RigOptions options;
  options.walk_s = 10;
  ProbingRig rig(dir, options);
  ASSERT_TRUE(rig.walked);
  storage::Archive& archive = rig.archive;
  daemon::ControlLoop& loop = rig.loop;
  daemon::Supervisor& supervisor = rig.supervisor;
  const auto ticks = [&] { return rig.ticks(); };

  supervisor.inject(models::FaultSet::parse(p.fault));
  const bool calibrates = *p.calibrated != '\0';
  // 40 robot seconds: the suspicion comes 3-7 s after the fault, the fall after it later
  const auto done = [&] { return calibrates && supervisor.counters().calibrations > 0; };
  test_support::wait_until_within(done, ticks, ticks() + 125 * 40, 120s);
  const auto c = supervisor.counters();
  EXPECT_GE(c.probes, 1) << p.fault;
  if (calibrates) {
    EXPECT_EQ(c.calibration.size(), 1u) << p.fault;
    EXPECT_TRUE(c.calibration.contains(p.calibrated)) << p.fault;
  } else {
    EXPECT_TRUE(c.calibration.empty()) << p.fault;
  }
  for (const auto& e : archive.fault_events()) {
    if (e.source != "detected" || e.kind != "offset") continue;
    const auto evidence = nlohmann::json::parse(e.evidence_json.value_or("{}"));
    EXPECT_EQ(e.joint_or_sensor, p.calibrated) << p.fault << ": a diagnosis the probe refuted was recorded";
    EXPECT_EQ(evidence.value("by", ""), "offset probe") << evidence.dump();
  }
  EXPECT_EQ(c.condition.find("offset"), std::string::npos) << p.fault << ": recovered for " << c.condition;
  supervisor.stop();
  loop.stop();
  EXPECT_EQ(archive.check(), "ok");
}

INSTANTIATE_TEST_SUITE_P(Walker, SuspectedOffset,
                         ::testing::Values(Suspicion{"ankle_roll_l:offset@20", "ankle_roll_l"},
                                           Suspicion{"hip_pitch_l:weak@0.6", ""}),
                         [](const auto& info) { return std::string(*info.param.calibrated ? "Found" : "Dismissed"); });

// Falls no diagnosis explains (daemon/fall_trials.hpp): hip_pitch_l at 0.6 of its torque,
// which the bench's daemon did not diagnose (its load says little; here weak is not judged
// at all), and the walker falls; the probe after each fall finds no offset. The robot tries
// the shipped repertoire's walkers, measured by its odometry, and deploys the best, which
// walks on the true body (the 20-s evaluation there).
TEST(Recovery, FallsNoDiagnosisExplainsAreAnsweredByTheRepertoiresWalkersOnTheRobot) {
  const fs::path dir = scratch("fall-trials");
  RigOptions options;
  options.detect.weak_saturated_fraction = 2.0;  // never
  options.odometry = true;
  options.repertoire_file = REGAIT_SOURCE_DIR "/models/repertoire/elvina.json";
  ProbingRig rig(dir, options);
  ASSERT_TRUE(rig.walked);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = static_cast<Machinery&>(rig);
  daemon::Supervisor& supervisor = rig.supervisor;
  const auto ticks = [&] { return rig.ticks(); };
  const auto stop = [&] { rig.stop(); };
  const models::FaultSet body = models::FaultSet::parse("hip_pitch_l:weak@0.6");
  const std::string walker = supervisor.counters().running_genome;
  ASSERT_TRUE(supervisor.evaluate(daemon_test::walker().genome, body).fell) << "the walker falls on this body";
  supervisor.inject(body);
  const bool answered = test_support::wait_until_within(
      [&] { return supervisor.counters().fall_trial_deployments > 0; }, ticks, ticks() + 125 * 150, 120s);
  const auto c = supervisor.counters();
  stop();
  ASSERT_TRUE(answered) << "falls: " << loop.status().falls << ", sessions: " << c.fall_trial_sessions
                        << ", diagnoses: " << c.diagnoses << ", walked in the last 20 s: "
                        << odometry.distance_over(20).value_or(-1) << " m (the SimHal: " << sim->truth().forward_m
                        << " m in all)";
  EXPECT_EQ(c.condition, "") << "nothing was diagnosed";
  EXPECT_NE(c.running_genome, walker);
  EXPECT_EQ(c.fall_trial_sessions, 1);
  daemon::ApiFacade api(model, supervisor, loop, sim, archive);
  EXPECT_EQ(api.status()["fall_trials"], nlohmann::json({{"sessions", 1}, {"deployments", 1}}));
  const evolution::Genome deployed = evolution::parse_genome(archive.genome(c.running_genome).text);
  const evolution::Outcome on_body = supervisor.evaluate(deployed, body);
  EXPECT_FALSE(on_body.fell);
  EXPECT_GT(on_body.distance_m, 0.5) << "the walker the robot chose walks on the true body";
}

// An offset the stance names but cannot size (daemon/fall_trials.hpp): ankle_roll_r 20
// units off, whose stance the probe ranks 6-9 units off on that joint, and whose standing
// test accepts none. The walker keeps falling; the trials walk it with the ranking's
// corrections at three sizes, and the one that keeps its pace is kept as a calibration (and
// refined by a probe): on the body it leaves, the walker walks (the 20-s evaluation there).
TEST(Recovery, AnOffsetTheStanceCannotSizeIsFoundByWalkingTheWalkerWithCorrections) {
  const fs::path dir = scratch("walked-correction");
  RigOptions options;
  options.detect.weak_saturated_fraction = 2.0;  // never: the falls stay unexplained
  options.odometry = true;
  options.repertoire = false;  // the corrections alone
  ProbingRig rig(dir, options);
  ASSERT_TRUE(rig.walked);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = static_cast<Machinery&>(rig);
  daemon::Supervisor& supervisor = rig.supervisor;
  const auto ticks = [&] { return rig.ticks(); };
  const auto stop = [&] { rig.stop(); };
  const models::FaultSet body = models::FaultSet::parse("ankle_roll_r:offset@-20");
  supervisor.inject(body);
  const bool corrected = test_support::wait_until_within(
      [&] { return supervisor.counters().fall_trial_deployments > 0; }, ticks, ticks() + 125 * 240, 180s);
  // the refining probe comes right after the correction (about 6 robot seconds)
  const auto refined_by = ticks() + 125 * 15;
  test_support::wait_until_within([&] { return ticks() >= refined_by; }, ticks, refined_by, 60s);
  const auto c = supervisor.counters();
  stop();
  ASSERT_TRUE(corrected) << "falls: " << loop.status().falls << ", sessions: " << c.fall_trial_sessions
                         << ", probes: " << c.probes << ", calibrations: " << c.calibrations;
  ASSERT_EQ(c.calibration.size(), 1u);
  EXPECT_EQ(c.calibration.begin()->first, "ankle_roll_r");
  EXPECT_NEAR(c.calibration.begin()->second, -20, 2) << "sized by the walks, refined by the stance";
  bool by_walks = false;
  for (const auto& e : archive.fault_events())
    by_walks |= e.source == "detected" && e.kind == "offset" && e.evidence_json &&
                e.evidence_json->find("walking trials") != std::string::npos;
  EXPECT_TRUE(by_walks) << "the correction is a diagnosis in fault_events, found by the walking trials";
  const models::FaultSet left = daemon::corrected_body(body, c.calibration);
  const evolution::Outcome there = supervisor.evaluate(daemon_test::walker().genome, left);
  EXPECT_FALSE(there.fell) << "left: " << left.to_string();
  EXPECT_GT(there.distance_m, 0.5) << "left: " << left.to_string();
  EXPECT_EQ(archive.check(), "ok");
}

class WeakCalibration : public ::testing::TestWithParam<const char*> {};

TEST_P(WeakCalibration, TheDiagnosedFactorIsNearTheInjectedOne) {
  const std::string fault = GetParam();
  const fs::path dir = scratch("weak-" + fault.substr(0, fault.find(':')));
  Machinery m(dir);
  auto& [model, archive, sim, hw, detector, odometry, observers, loop] = m;
  daemon::RecoveryConfig rc = m.recovery(dir);
  rc.budget_minutes = 0.1;
  rc.population = 16;
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, sim::run_preset("default").evaluation, rc);
  supervisor.deploy_intact(daemon_test::walker().genome);
  loop.start();
  supervisor.start();
  ASSERT_TRUE(wait_until([&] { return loop.status().ticks > 125 * 8; }, 30s));
  const models::Fault injected = models::FaultSet::parse(fault).faults().front();
  supervisor.inject(models::FaultSet({injected}));
  std::optional<double> factor;
  // within robot seconds of the loop's ticks (a loaded machine ticks slower), then the
  // supervisor's calibration (simulations, bounded by the clock)
  const auto ticks = [&] { return loop.status().ticks; };
  ASSERT_TRUE(test_support::wait_until_within([&] { return supervisor.counters().diagnoses > 0; }, ticks,
                                              ticks() + 125 * 60, 120s))
      << fault << ": no diagnosis within 60 robot seconds";
  ASSERT_TRUE(wait_until(
      [&] {
        for (const auto& e : archive.fault_events())
          if (e.source == "detected" && e.joint_or_sensor == injected.target && e.kind == "weak")
            factor = nlohmann::json::parse(e.params_json).at(0).get<double>();
        return factor.has_value();
      },
      60s))
      << fault << ": no weak diagnosis";
  supervisor.stop();
  loop.stop();
  EXPECT_NEAR(*factor, injected.params[0], 0.1 + 1e-9) << fault;
}

INSTANTIATE_TEST_SUITE_P(Walker, WeakCalibration, ::testing::Values("hip_pitch_r:weak@0.5", "knee_l:weak@0.3"));

// The load calibration can read a servo stronger than it is: the bench's
// ankle_pitch_r:weak@0.3 under the walker was calibrated @0.6, where the walker is
// predicted to walk 0.96 m; on the robot it walked backwards. Once the robot has shown
// that for trial_s, the factor is chosen again by the progress measured (the odometry).
TEST(Recovery, AWeakFactorTheRobotsProgressContradictsIsRecalibrated) {
  const fs::path dir = scratch("recalibrate");
  Machinery m(dir);
  auto& [model, archive, sim, hw, detector, odometry, observers, walked] = m;
  daemon::RecoveryConfig rc = m.recovery(dir);
  rc.budget_minutes = 0.1;
  rc.population = 16;
  rc.repertoire = false;
  daemon::Supervisor supervisor(model, archive, walked, detector, sim, sim::run_preset("default").evaluation, rc);
  supervisor.set_odometry(&odometry);
  supervisor.deploy_intact(daemon_test::walker().genome);
  walked.start();
  supervisor.start();
  const auto ticks = [&] { return walked.status().ticks; };
  ASSERT_TRUE(wait_until([&] { return ticks() > 125 * 10; }, 30s));
  supervisor.inject(models::FaultSet::parse("ankle_pitch_r:weak@0.3"));
  const auto factor = [&]() -> std::optional<double> {
    const auto c = models::FaultSet::parse(supervisor.counters().condition);
    for (const auto& f : c.faults())
      if (f.target == "ankle_pitch_r" && f.kind == models::FaultKind::weak) return f.params.at(0);
    return std::nullopt;
  };
  // the diagnosis within robot seconds of the loop's ticks; its calibration and the
  // recalibration are the supervisor's simulations, bounded by the clock (a loaded machine
  // runs them slower while the loop ticks on)
  ASSERT_TRUE(test_support::wait_until_within([&] { return supervisor.counters().diagnoses > 0; }, ticks,
                                              ticks() + 125 * 60, 120s))
      << "no diagnosis within 60 robot seconds";
  ASSERT_TRUE(wait_until([&] { return factor().has_value(); }, 60s)) << supervisor.counters().condition;
  const double first = *factor();
  std::cerr << "diagnosed ankle_pitch_r:weak@" << first << "\n";
  const bool recalibrated = wait_until([&] { return factor() && *factor() <= 0.4; }, 90s);
  std::cerr << "then: " << supervisor.counters().condition << "\n";
  supervisor.stop();
  walked.stop();
  EXPECT_TRUE(recalibrated) << "the diagnosed factor stayed " << first;
  EXPECT_EQ(archive.check(), "ok");
}

// What this is about: SIGTERM in the middle of a recovery stops the evolution child, ends
// the recover run `stopped` and the daemon in the fallback pose. So it waits for the
// recovery, with deadlines that do not depend on how fast the machine is: the diagnosis
// comes from frames, so within robot seconds of the daemon's own tick counter (a loaded
// machine ticks slower; it once gave the diagnosis too late for a wall-clock bound); the
// child's start is the supervisor's work, bounded by the clock.
TEST(DaemonBinary, SigtermStopsCleanly) {
  const fs::path dir = scratch("sigterm");
  const fs::path config = daemon_test::write_test_config(dir);
  daemon_test::DaemonProcess daemon(dir / "daemon.log",
                                    {"--config", config.string(), "--inject", "knee_l:locked", "--inject-after", "4"});
  // injected after 4 robot seconds; diagnosed within a few more (measured: within the
  // next summary line); 60 is the bound
  ASSERT_TRUE(daemon.wait_for_log("event=diagnosis fault=knee_l:locked", 4 + 60)) << daemon.log();
  ASSERT_TRUE(wait_until([&] { return daemon.log_has("recovery.child_started"); }, 60s)) << daemon.log();
  const std::string started = daemon.log();
  const auto at = started.find("recovery.child_started pid=");
  const pid_t child = std::stoi(started.substr(at + 27));
  ASSERT_EQ(::kill(child, 0), 0) << "the evolution child runs";
  daemon.signal(SIGTERM);
  // the supervisor gives its child 8 s to stop, then SIGKILL
  const auto status = daemon.wait(40s);
  ASSERT_TRUE(status) << daemon.log();
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << *status;
  const std::string text = daemon.log();
  EXPECT_NE(text.find("event=daemon.stopping signal="), std::string::npos) << text;
  EXPECT_EQ(text.find("signal=run-for"), std::string::npos) << "stopped by SIGTERM, not by its backstop";
  EXPECT_NE(text.find("event=daemon.stop "), std::string::npos) << text;
  EXPECT_NE(text.find("last_command=stand"), std::string::npos) << "ends in the fallback pose";
  EXPECT_NE(text.find("mode=stopped hal=inactive"), std::string::npos);
  EXPECT_NE(text.find("recovery.child_stopped"), std::string::npos);
  EXPECT_NE(::kill(child, 0), 0) << "the child is gone";
  storage::Archive::Options read_only;
  read_only.mode = storage::Archive::Mode::read_only;
  storage::Archive archive((dir / "archive.db").string(), read_only);
  EXPECT_EQ(archive.check(), "ok");
  bool recover_run = false;
  for (const auto& r : archive.runs()) {
    if (r.kind == storage::RunKind::recover) {
      recover_run = true;
      EXPECT_EQ(r.status, storage::RunStatus::stopped);
    }
  }
  EXPECT_TRUE(recover_run);
}

}  // namespace
