#include "daemon/robot_trials.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <thread>

#include "base/log.hpp"
#include "sim/evaluation.hpp"

namespace regait::daemon {

namespace {

using SteadyClock = std::chrono::steady_clock;

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(SteadyClock::now().time_since_epoch()).count();
}

// The SimHal's ground truth as a mark of the odometry's kind (the same travel_between).
OdometryMark truth_mark(const hal::SimHal& sim) {
  const hal::SimTruth t = sim.truth();
  OdometryMark m;
  m.x_m = t.x_m;
  m.y_m = t.y_m;
  m.yaw_rad = t.yaw_rad;
  return m;
}

constexpr double kHeatingWhileResting = 3.0;  // °C over the rest's start: the rest does not cool

LoopConfig loop_config(const models::RobotModel& model, FallbackPolicy fallback = FallbackPolicy::hold_stand) {
  LoopConfig loop;
  loop.rate_hz = model.world.control_hz;
  loop.fallback = fallback;
  return loop;
}

}  // namespace

void validate(const TrialConfig& c) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("trials: " + what); };
  if (c.walk_ticks < 1) fail("walk_ticks must be at least 1");
  if (c.settle_ticks < 1) fail("settle_ticks must be at least 1");
  if (c.rest_above_c && c.rest_until_c && *c.rest_until_c > *c.rest_above_c)
    fail("rest_until_c must not be above rest_above_c");
  if (!(c.max_rest_s >= 0)) fail("max_rest_s must be at least 0");
  if (!(c.stand_up_timeout_s > 0)) fail("stand_up_timeout_s must be positive");
  if (!(c.fall_penalty_m >= 0)) fail("fall_penalty_m must be at least 0");
  if (!(c.time_scale >= 0) || !std::isfinite(c.time_scale)) fail("time_scale must be 0 or positive");
}

RobotTrials::RobotTrials(hal::HardwareComponent& hardware, std::shared_ptr<const models::RobotModel> model,
                         TrialConfig config, const hal::SimHal* truth)
    : hardware_(hardware),
      model_(std::move(model)),
      config_(config),
      truth_(truth),
      rate_hz_(model_->world.control_hz),
      tick_(loop_config(*model_), sim::start_pose(*model_)),
      limp_tick_(loop_config(*model_, FallbackPolicy::torque_off), sim::start_pose(*model_)),
      odometry_(model_) {
  validate(config_);
  // the rest thresholds, from the servos' shutdown temperature where not given
  const double ambient = model_->world.ambient_c;
  double shutdown = 0;
  for (const models::Joint& j : model_->joints) {
    shutdown = std::max(shutdown, j.servo.shutdown_c);
    cooling_time_s_ = std::max(cooling_time_s_, j.servo.thermal_time_s);
  }
  rest_above_c_ = config_.rest_above_c.value_or(ambient + 0.40 * (shutdown - ambient));
  rest_until_c_ = config_.rest_until_c.value_or(std::min(rest_above_c_, ambient + 0.25 * (shutdown - ambient)));
  if (rest_until_c_ > rest_above_c_) throw std::invalid_argument("trials: rest_until_c must not be above rest_above_c");
  // A bus whose servos are still powering up fails its first configuration: tried again
  // for a few seconds, as the daemon's loop recovers its HAL.
  const auto give_up = SteadyClock::now() + std::chrono::seconds(10);
  while (hardware_.state() != hal::State::active) {
    if (hardware_.state() == hal::State::unconfigured) hardware_.configure();
    if (hardware_.state() == hal::State::inactive) hardware_.activate();
    if (hardware_.state() == hal::State::active) break;
    if (SteadyClock::now() >= give_up)
      throw std::runtime_error("trials: the HAL (" + hardware_.backend().name() + ") is not active: " +
                               hardware_.last_error());
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    if (hardware_.state() == hal::State::error) hardware_.recover();
  }
}

TickReport RobotTrials::tick(bool torque_off) {
  if (stop_ && stop_()) {
    tick_.set_controller(nullptr);
    tick_.run(hardware_, &observers_);  // the stand pose commanded, the robot left standing
    throw TrialsStopped("trials: stopped");
  }
  if (config_.time_scale > 0) {
    const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / (rate_hz_ * config_.time_scale)));
    const std::int64_t now = steady_ns();
    if (next_tick_ns_ == 0 || now - next_tick_ns_ > 20 * period_ns) next_tick_ns_ = now;  // start, or far behind
    if (next_tick_ns_ > now) std::this_thread::sleep_for(std::chrono::nanoseconds(next_tick_ns_ - now));
    next_tick_ns_ += period_ns;
  }
  last_ = torque_off ? &limp_tick_ : &tick_;
  const TickReport report = last_->run(hardware_, &observers_);
  if (report.hal_error)
    throw std::runtime_error("trials: the HAL (" + hardware_.backend().name() + ") failed: " + hardware_.last_error());
  // each servo's temperature readings smoothed over a second: single readings are noisy
  // (the hottest of twelve more so), and a rest decided on them ends early, or never
  const double share = ticks_ == 0 ? 1 : 1 / rate_hz_;
  for (int j = 0; j < hal::kJointCount; ++j)
    smoothed_c_[j] += share * (last_->frame().joints[j].temperature_c - smoothed_c_[j]);
  ++ticks_;
  return report;
}

const hal::Frame& RobotTrials::frame() const noexcept { return last_->frame(); }

double RobotTrials::hottest() const noexcept { return *std::max_element(smoothed_c_.begin(), smoothed_c_.end()); }

void RobotTrials::rest(TrialReport& report) {
  tick();  // a fresh reading
  const double start_c = hottest();
  if (start_c <= rest_above_c_) return;
  // the thermal model's expectation: the hottest relaxes towards ambient with the time constant
  const double ambient = model_->world.ambient_c;
  const double expected_s =
      cooling_time_s_ * std::log(std::max(1.0, (start_c - ambient) / std::max(1e-9, rest_until_c_ - ambient)));
  log::info("trials.rest", {{"hottest_c", log::fixed(start_c, 1)}, {"until_c", log::fixed(rest_until_c_, 1)},
                            {"expected_s", log::fixed(expected_s, 1)}});
  const auto limit = static_cast<std::uint64_t>(config_.max_rest_s * rate_hz_);
  std::uint64_t rested = 0;
  bool torque_off = false;
  double heating_from_c = start_c;
  while (hottest() > rest_until_c_) {
    // a servo that heats while the robot stands (a strained pose: a walk that ended with
    // the feet where the stand pose does not put them, the legs pushing against each
    // other through the floor) does not cool by standing: the rest goes on with the
    // torque off (the robot may sink; it is stood up before the next walk)
    if (hottest() > heating_from_c + kHeatingWhileResting) {
      if (torque_off) {
        // still heating (a simulated torque off holds the joints where they are, strain
        // and all): standing longer would only cook them; the next walk, or the stand-up
        // after its fall, changes the stance
        log::warn("trials.rest_abandoned", {{"hottest_c", log::fixed(hottest(), 1)}, {"from_c", log::fixed(start_c, 1)}});
        break;
      }
      log::warn("trials.rest_torque_off", {{"hottest_c", log::fixed(hottest(), 1)}, {"from_c", log::fixed(start_c, 1)}});
      torque_off = true;
      heating_from_c = hottest();
    }
    if (rested >= limit) {
      throw std::runtime_error("trials: the servos did not cool to " + log::fixed(rest_until_c_, 1) + " °C in " +
                               log::fixed(config_.max_rest_s, 1) + " s of rest (hottest " + log::fixed(hottest(), 1) +
                               " °C)");
    }
    tick(torque_off);
    ++rested;
  }
  report.rest_torque_off = torque_off;
  report.rest_s = static_cast<double>(rested) / rate_hz_;
  report.expected_rest_s = expected_s;
  rest_s_ += report.rest_s;
  log::info("trials.rested", {{"s", log::fixed(report.rest_s, 1)}, {"hottest_c", log::fixed(hottest(), 1)}});
}

bool RobotTrials::wait_standing(bool fallen_before) {
  bool fell = fallen_before;
  const auto limit = static_cast<std::uint64_t>(config_.stand_up_timeout_s * rate_hz_);
  std::uint64_t waited = 0;
  int standing = 0;
  while (standing < config_.settle_ticks) {
    const TickReport report = tick();
    if (!frame().imu.present || frame().foot_count == 0) {
      throw std::runtime_error("trials: the " + hardware_.backend().name() +
                               " HAL reports no IMU or no foot switches: the robot cannot measure its own "
                               "progress (the odometry needs both)");
    }
    fell = fell || report.fell;
    const bool down = tick_.fallen() || !odometry_.status().tracking;
    standing = down ? 0 : standing + 1;
    if (down && ++waited > limit) {
      throw NotStoodUp("trials: the robot has not stood up within " + log::fixed(config_.stand_up_timeout_s, 1) +
                       " s of the last trial (stand it up, and start again)");
    }
  }
  return fell;
}

TrialReport RobotTrials::run(evolution::Controller& controller, int walk_ticks) {
  if (walk_ticks <= 0) walk_ticks = config_.walk_ticks;
  if (stop_ && stop_()) throw TrialsStopped("trials: stopped");  // none begun once stopped
  TrialReport report;
  report.trial = ++trials_;
  tick_.set_controller(nullptr);
  rest(report);
  wait_standing(false);

  // 3. the walk, from the stand pose
  const OdometryMark start = odometry_.mark();
  const std::uint64_t stance_changes = odometry_.status().stance_changes;
  const std::optional<OdometryMark> truth_start = truth_ ? std::optional(truth_mark(*truth_)) : std::nullopt;
  report.hottest_start_c = hottest();
  tick_.set_controller(&controller);
  int walked = 0;
  bool fell = false;
  while (walked < walk_ticks && !fell) {
    fell = tick().fell;
    ++walked;
  }
  const Travel travel = travel_between(start, odometry_.mark());
  if (truth_start) report.truth_forward_m = travel_between(*truth_start, truth_mark(*truth_)).forward_m;
  report.hottest_end_c = hottest();
  tick_.set_controller(nullptr);

  evolution::Outcome& o = report.outcome;
  o.distance_m = travel.forward_m;
  o.lateral_m = std::abs(travel.left_m);
  o.heading_deg = travel.turn_rad * 180 / std::numbers::pi;
  o.survived_ticks = walked;
  o.fell = fell;
  o.steps = static_cast<int>(odometry_.status().stance_changes - stance_changes);
  o.fitness = travel.forward_m - (fell ? config_.fall_penalty_m : 0);

  // 4. standing again (a fallen robot stood up) before anything else is tried
  report.stood_up = wait_standing(fell);
  return report;
}

bool RobotTrials::hold(int ticks, FrameObserver* observer) {
  if (stop_ && stop_()) throw TrialsStopped("trials: stopped");
  tick_.set_controller(nullptr);
  bool fell = false;
  for (int t = 0; t < ticks && !fell; ++t) {
    fell = tick().fell;
    if (observer) observer->observe(frame(), last_->command());
  }
  return !fell;
}

RobotTrials::Standing RobotTrials::stand_within(int ticks, FrameObserver* observer) {
  if (stop_ && stop_()) throw TrialsStopped("trials: stopped");
  tick_.set_controller(nullptr);
  int standing = 0;
  bool was_upright = false;
  for (int t = 0; t < ticks; ++t) {
    tick();
    if (observer) observer->observe(frame(), last_->command());
    const bool down = tick_.fallen() || !odometry_.status().tracking;
    standing = down ? 0 : standing + 1;
    if (standing >= config_.settle_ticks) return Standing::stands;
    // upright by the IMU, for however short: a robot stood up that tips over again at once
    was_upright = was_upright || (frame().imu.present && cos_tilt(frame().imu) > std::cos(kUprightTiltRad));
  }
  return was_upright ? Standing::falls_again : Standing::down;
}

evolution::Outcome RobotGaitEvaluator::evaluate(const evolution::GaitTable& table) const {
  evolution::GaitController controller(table);
  const TrialReport report = trials_.run(controller, walk_ticks_);
  if (on_trial_) on_trial_(evolution::content_hash(table), report);
  return report.outcome;
}

evolution::Outcome RobotEvaluator::evaluate(const evolution::Genome& genome) const {
  const DeployedController deployed(genome, controller_, layout_);
  evolution::VrmController controller(deployed.program, deployed.settings, deployed.mirror);
  const TrialReport report = trials_.run(controller, walk_ticks_);
  if (on_trial_) on_trial_(deployed.hash, report);
  return report.outcome;
}

}  // namespace regait::daemon
