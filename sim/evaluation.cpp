#include "sim/evaluation.hpp"

#include <cmath>
#include <numbers>
#include <vector>

namespace regait::sim {

namespace {

double wrap_angle(double a) {
  while (a > std::numbers::pi) a -= 2 * std::numbers::pi;
  while (a <= -std::numbers::pi) a += 2 * std::numbers::pi;
  return a;
}

// Per-foot bookkeeping for steps and slip. A stance lasts from one real touch-down to
// the next real lift-off; losses of contact too short or too low to be a step (vibration)
// do not end it. Slip is the horizontal displacement of the foot over each stance, so
// jitter does not add up while sliding, skating and vibrating forward all do.
struct FootTrack {
  bool in_contact = true;
  int air_ticks = 0;
  double max_clearance_m = 0;
  Eigen::Vector2d stance_start = Eigen::Vector2d::Zero();  // m, where the stance began
  Eigen::Vector2d lift_off = Eigen::Vector2d::Zero();      // m, where contact was last lost
};

// Follows one evaluation tick by tick and produces its Measurements.
class GaitMeter {
 public:
  GaitMeter(const SimState& s, const EvaluationConfig& config) : config_(config) {
    const models::RobotModel& m = s.model();
    head_start_ = s.head_position().z();
    torso_start_ = s.body_position(m.torso_body);
    last_yaw_ = s.torso_yaw();
    for (int f = 0; f < s.foot_count(); ++f) {
      FootTrack t;
      const Eigen::Vector3d p = s.body_position(s.foot_body(f));
      t.stance_start = p.head<2>();
      feet_.push_back(t);
      foot_start_.push_back(p);
      sole_start_.push_back(s.body_lowest_z(s.foot_body(f)));
    }
  }

  void observe(const SimState& s) {
    const double dt = 1.0 / s.model().world.control_hz;
    for (int j = 0; j < kJointCount; ++j) energy_ += std::abs(s.joint_torque(j) * s.joint_velocity(j)) * dt;
    heading_ += wrap_angle(s.torso_yaw() - last_yaw_);
    last_yaw_ = s.torso_yaw();
    for (int f = 0; f < s.foot_count(); ++f) {
      FootTrack& t = feet_[f];
      const Eigen::Vector2d p = s.body_position(s.foot_body(f)).head<2>();
      const bool contact = s.foot_in_contact(f);
      if (!contact) {
        if (t.in_contact) t.lift_off = p;
        ++t.air_ticks;
        t.max_clearance_m = std::max(t.max_clearance_m, s.body_lowest_z(s.foot_body(f)) - sole_start_[f]);
      } else if (!t.in_contact) {
        if (t.air_ticks >= config_.step_min_air_ticks &&
            t.max_clearance_m >= config_.step_min_clearance_m) {
          ++steps_;
          // forward is -y: the foot landed ahead of where it lifted off
          if (t.lift_off.y() - p.y() >= config_.forward_step_min_m) ++forward_steps_;
          slip_ += (t.lift_off - t.stance_start).norm();
          t.stance_start = p;
        }
        t.air_ticks = 0;
        t.max_clearance_m = 0;
      }
      t.in_contact = contact;
    }
  }

  int steps() const { return steps_; }

  bool fallen(const SimState& s) const {
    return s.head_position().z() < config_.fall_height_fraction * head_start_ ||
           s.torso_tilt() > config_.fall_tilt_rad;
  }

  Measurements measure(const SimState& s, bool fell) const {
    const models::RobotModel& m = s.model();
    Measurements out;
    out.head_start_m = head_start_;
    out.head_stop_m = s.head_position().z();
    const Eigen::Vector3d torso = s.body_position(m.torso_body);
    out.torso_forward_m = -(torso.y() - torso_start_.y());
    out.lateral_m = std::abs(torso.x() - torso_start_.x());
    out.heading_rad = heading_;
    out.slip_m = slip_;
    out.energy_j = energy_;
    // The stance still going on at the end counts up to now (or to its lift-off).
    for (int f = 0; f < s.foot_count(); ++f) {
      const FootTrack& t = feet_[f];
      const Eigen::Vector2d end = t.in_contact ? s.body_position(s.foot_body(f)).head<2>() : t.lift_off;
      out.slip_m += (end - t.stance_start).norm();
    }
    out.steps = steps_;
    out.forward_steps = forward_steps_;
    out.fell = fell;
    // Feet in model order: the first foot is the left one in elvina; eq. 2 sums both.
    double feet_dx = 0;
    for (int f = 0; f < s.foot_count(); ++f) {
      const Eigen::Vector3d d = s.body_position(s.foot_body(f)) - foot_start_[f];
      (f == 0 ? out.foot_dy_left_m : out.foot_dy_right_m) += d.y();
      feet_dx += d.x() / s.foot_count();
    }
    out.feet_lateral_m = std::abs(feet_dx);
    return out;
  }

 private:
  const EvaluationConfig& config_;
  double head_start_ = 0;
  Eigen::Vector3d torso_start_;
  double last_yaw_ = 0;
  double heading_ = 0;
  double slip_ = 0;
  double energy_ = 0;
  int steps_ = 0;
  int forward_steps_ = 0;
  std::vector<FootTrack> feet_;
  std::vector<Eigen::Vector3d> foot_start_;
  std::vector<double> sole_start_;
};

bool at_rest(const SimState& s, const EvaluationConfig& c) {
  for (int b = 0; b < static_cast<int>(s.model().bodies.size()); ++b) {
    if (s.body_linear_velocity(b).squaredNorm() > c.rest_speed_m_s * c.rest_speed_m_s) return false;
    if (s.body_angular_velocity(b).squaredNorm() > c.rest_angular_speed_rad_s * c.rest_angular_speed_rad_s)
      return false;
  }
  return true;
}

}  // namespace

evolution::JointUnits start_pose(const models::RobotModel& model) {
  evolution::JointUnits start{};
  for (int k = 0; k < kJointCount; ++k) start[k] = model.joints[k].start_units;
  return start;
}

EvaluationConfig without_early_stops(EvaluationConfig config) {
  config.stop_at_rest = false;
  config.stall_ticks = 0;
  return config;
}

EvaluationResult run_evaluation(const std::shared_ptr<const models::RobotModel>& model,
                                evolution::Controller& controller, const EvaluationConfig& config,
                                TickObserver* observer, int ticks_override) {
  SimState state(model);
  controller.reset(start_pose(*model));
  GaitMeter meter(state, config);
  ServoTargets targets{};
  const int ticks = ticks_override >= 0 ? ticks_override : config.ticks;

  bool fell = false;
  bool stopped_early = false;
  int survived = 0;
  int rest_run = 0;  // consecutive ticks at rest while the controller holds its posture
  while (survived < ticks && !stopped_early) {
    controller.step(state.measured_units(), targets);
    state.step(targets);
    if (state.diverged()) break;
    ++survived;
    meter.observe(state);
    if (observer) observer->on_tick(state, targets);
    if (meter.fallen(state)) {
      fell = true;
      break;
    }
    if (config.stop_at_rest) {
      rest_run = controller.holds_posture() && at_rest(state, config) ? rest_run + 1 : 0;
      stopped_early = rest_run >= config.rest_ticks;
    }
    if (config.stall_ticks > 0 && survived == config.stall_ticks && meter.steps() == 0) stopped_early = true;
  }
  EvaluationResult result;
  if (state.diverged()) {
    result.outcome.diverged = true;
    result.outcome.fell = true;
    result.outcome.survived_ticks = survived;
    result.outcome.fitness = kFailedFitness;
    return result;
  }
  if (stopped_early) survived = ticks;
  result.measurements = meter.measure(state, fell);
  result.measurements.survived_fraction = static_cast<double>(survived) / std::max(ticks, 1);
  if (stopped_early) {
    // A recording still gets every tick; the outcome is that of the robot when it stopped.
    for (int t = state.tick(); observer && t < ticks && !state.diverged(); ++t) {
      controller.step(state.measured_units(), targets);
      state.step(targets);
      observer->on_tick(state, targets);
    }
  }
  // A gait that falls right after the window is not a gait: hold the last targets a
  // little longer and run the fall test only.
  for (int t = 0; !fell && !stopped_early && t < config.settle_ticks; ++t) {
    state.step(targets);
    fell = state.diverged() || meter.fallen(state);
  }
  result.measurements.fell = fell;

  const Measurements& m = result.measurements;
  evolution::Outcome& o = result.outcome;
  o.fitness = fitness(m, config.fitness);
  o.distance_m = m.torso_forward_m;
  o.lateral_m = m.lateral_m;
  o.heading_deg = m.heading_rad * 180.0 / std::numbers::pi;
  o.survived_ticks = survived;
  o.fell = fell;
  o.steps = m.steps;
  o.slip_m = m.slip_m;
  o.energy_j = m.energy_j;
  return result;
}

SimEvaluator::SimEvaluator(std::shared_ptr<const models::RobotModel> model, EvaluationConfig config)
    : model_(std::move(model)), config_(std::move(config)) {}

evolution::JointLayout joint_layout(const models::RobotModel& model) {
  if (model.joints.size() != static_cast<std::size_t>(evolution::kJointCount)) {
    throw std::invalid_argument("joint_layout: the model has " + std::to_string(model.joints.size()) +
                                " joints, the VRM drives " + std::to_string(evolution::kJointCount));
  }
  evolution::JointLayout layout = evolution::JointLayout::identity();
  const auto index_of = [&](const std::string& name) {
    for (int j = 0; j < evolution::kJointCount; ++j) {
      if (model.joints[j].name == name) return j;
    }
    return -1;
  };
  for (int l = 0; l < evolution::kJointCount; ++l) {
    const std::string& name = model.joints[l].name;
    const bool left = name.size() > 2 && name.ends_with("_l");
    const int r = left ? index_of(models::mirrored_name(name)) : -1;
    if (r < 0) continue;
    layout.partner[l] = static_cast<std::uint8_t>(r);
    layout.partner[r] = static_cast<std::uint8_t>(l);
    layout.primary[r] = false;
  }
  // Flat feet: each ankle against the joints above it in its plane, on each side.
  const auto couple = [&](const std::string& ankle, std::initializer_list<std::string> above) {
    const int a = index_of(ankle);
    if (a < 0) return;
    for (const std::string& name : above) {
      const int j = index_of(name);
      if (j < 0) continue;
      layout.above[a][layout.couplings[a]++] = static_cast<std::uint8_t>(j);
    }
  };
  for (const std::string side : {"_l", "_r"}) {
    couple("ankle_pitch" + side, {"hip_pitch" + side, "knee" + side});
    couple("ankle_roll" + side, {"hip_roll" + side});
  }
  return layout;
}

evolution::VrmController make_vrm_controller(const evolution::Genome& genome, const EvaluationConfig& config,
                                             const models::RobotModel& model) {
  return evolution::VrmController(std::make_shared<const evolution::Program>(genome), config.controller,
                                  joint_layout(model));
}

evolution::Outcome SimEvaluator::evaluate(const evolution::Genome& genome) const {
  evolution::VrmController controller = make_vrm_controller(genome, config_, *model_);
  return run_evaluation(model_, controller, config_).outcome;
}

SimGaitEvaluator::SimGaitEvaluator(std::shared_ptr<const models::RobotModel> model, EvaluationConfig config)
    : model_(std::move(model)), config_(std::move(config)) {}

evolution::Outcome SimGaitEvaluator::evaluate(const evolution::GaitTable& table) const {
  evolution::GaitController controller(table);
  return run_evaluation(model_, controller, config_).outcome;
}

}  // namespace regait::sim
