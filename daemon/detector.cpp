#include "daemon/detector.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "models/faults.hpp"

namespace regait::daemon {

namespace {

constexpr models::FaultKind kJointKind[3] = {models::FaultKind::limp, models::FaultKind::locked,
                                             models::FaultKind::weak};

// The configuration's limits, checked before any part is built from it.
const DetectorConfig& validated(const DetectorConfig& config) {
  if (config.window_ticks < 8 || config.window_ticks > JointWindows::kMaxWindow)
    throw std::invalid_argument("detector.window_ticks must be 8.." + std::to_string(JointWindows::kMaxWindow));
  if (config.evaluate_every < 1) throw std::invalid_argument("detector.evaluate_every must be >= 1");
  if (config.tilt_window_ticks < 2 * config.evaluate_every ||
      config.tilt_window_ticks > TiltEstimate::kBlocks * config.evaluate_every)
    throw std::invalid_argument("detector.tilt_window_ticks must be 2..64 judgement periods");
  return config;
}

}  // namespace

Detector::Detector(std::shared_ptr<const models::RobotModel> model, DetectorConfig config)
    : model_(std::move(model)),
      config_(validated(config)),
      channels_(models::sensor_channels(*model_)),
      joints_(*model_, config_.window_ticks, config_.max_lag_ticks),
      tilt_(*model_, config_.tilt_window_ticks / config_.evaluate_every, config_.tilt_max_rate,
            config_.tilt_min_stance_ticks) {
  for (int j = 0; j < hal::kJointCount; ++j) {
    const std::string& name = model_->joints[j].name;
    position_channel_[j] = models::channel_index(channels_, name + ".position");
    position_sigma_[j] = model_->joints[j].servo.position_noise_units;
  }
  imu_channel_ = models::channel_index(channels_, "imu.orientation");
  frozen_.resize(channels_.size());
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const auto kind = channels_[c].kind;
    // Only a channel with noise proves it is alive by changing.
    frozen_[c].present = channels_[c].noise > 0 &&
                         (kind == models::ChannelKind::servo_position || kind == models::ChannelKind::servo_load ||
                          kind == models::ChannelKind::servo_temperature ||
                          kind == models::ChannelKind::imu_orientation);
  }
  joint_verdicts_.resize(hal::kJointCount * kJointKinds);
  dead_verdicts_.resize(channels_.size());
  noise_verdicts_.resize(hal::kJointCount);

  tilt_onset_.fill(-1);
  gait_ticks_ = config_.gait_settle_ticks;  // the first controller's start is the start-up's
}

void Detector::judge_offsets(std::uint64_t sequence, const std::array<bool, hal::kJointCount>& busy,
                             const std::array<Evidence, hal::kJointCount>& evidence) noexcept {
  tilt_.close_block();
  const int legs = tilt_.legs();
  std::array<TiltResidual, hal::kMaxFeet> r{};
  for (int f = 0; f < legs; ++f) r[f] = tilt_.residual(f);

  if (!config_.detect_offset || legs < 2) return;
  const bool settled = upright_ticks_ >= config_.tilt_upright_settle_ticks;

  for (int f = 0; f < legs; ++f) {
    const TiltEstimate::LegChain& c = tilt_.leg(f);
    if (c.n == 0) continue;
    bool chain_busy = false;  // another fault of this leg explains a residual better
    for (int k = 0; k < c.n; ++k) chain_busy |= busy[c.joints[k]];
    // the other legs, for comparison: a residual every leg shares is not a leg's fault
    // (a tilted floor, an IMU mounted askew, a push)
    int other = -1;
    for (int g = 0; g < legs; ++g)
      if (g != f && tilt_.leg(g).n > 0 && (other < 0 || r[g].ticks > r[other].ticks)) other = g;
    if (other < 0) continue;
    const bool enough = r[f].ticks >= config_.tilt_min_stance_ticks && r[other].ticks >= config_.tilt_min_stance_ticks;
    // no judgement: the verdicts stay as they are
    const bool judged = tilt_judged_.load(std::memory_order_relaxed);
    if (!enough || !settled || chain_busy || baselining() || !judged) continue;
    for (int a = 0; a < 2; ++a) {
      const int joint = a == 0 ? c.roll_joint : c.pitch_joint;
      if (joint < 0) continue;
      const double mine = a == 0 ? r[f].roll : r[f].pitch;
      const double theirs = a == 0 ? r[other].roll : r[other].pitch;
      const bool candidate = offset_pattern(mine, theirs);
      Evidence e = evidence[joint];
      e.tilt_residual_rad = mine;
      e.other_leg_residual_rad = theirs;
      e.stance_ticks = r[f].ticks;

      // The residual's onset (the epoch it became a candidate), for how long an
      // undecided offset has waited.
      const int k = f * 2 + a;
      Verdict& ov = offset_verdicts_[k];
      Verdict& dv = drift_verdicts_[k];
      const bool healthy = std::abs(mine) < 0.5 * config_.offset_tilt_rad;
      if (candidate && tilt_onset_[k] < 0) tilt_onset_[k] = static_cast<std::int64_t>(tilt_.epochs());
      if (healthy && !ov.diagnosed && !dv.diagnosed) tilt_onset_[k] = -1;

      // Offset or drift: over the drift history, is the residual a step (an offset
      // appearing) or a ramp that follows a servo's temperature (a drift)? docs/daemon.md.
      const TiltEstimate::DriftFit fit = candidate ? tilt_.fit_drift(f, a) : TiltEstimate::DriftFit{};
      e.drift_r2 = fit.r2;
      e.temperature_rise_c = fit.rise_c;
      const bool telling = fit.joint >= 0 && fit.rise_c >= config_.drift_min_rise_c &&
                           fit.epochs >= config_.drift_min_epochs;
      const bool drift = telling && fit.r2 >= config_.drift_min_r2;
      // A ramp that fits better than a step, but not yet clearly: the offset waits for
      // more epochs (at most drift_decide_epochs since the residual's onset).
      const std::int64_t since_onset =
          tilt_onset_[k] < 0 ? 0 : static_cast<std::int64_t>(tilt_.epochs()) - tilt_onset_[k];
      const bool undecided = !drift && fit.joint >= 0 && fit.rise_c >= config_.drift_min_rise_c && fit.r2 > 0 &&
                             since_onset < config_.drift_decide_epochs;
      const double units = tilt_.offset_units_of(joint, a, mine);
      const double conf = confidence_of(std::abs(mine), config_.offset_tilt_rad);
      // A drift is kept while the chain's residual stays (a drifting leg tilts the gait,
      // and the other leg's residual rises too); an offset and a drift of one chain
      // exclude each other, the drift superseding the offset.
      const bool drift_candidate = (candidate && drift) || (dv.diagnosed && !healthy);
      if (drift_candidate && dv.would_diagnose(config_.offset_confirm_evaluations) && ov.diagnosed) {
        push({DetectorEvent::Type::cleared, ov.target, models::FaultKind::offset, 0, false, 0, sequence, e});
        ov = Verdict{};
      }
      verdict(ov, candidate && !drift && !undecided && !dv.diagnosed, joint, models::FaultKind::offset,
              std::clamp(std::round(units), -64.0, 64.0), true, conf, e, sequence, config_.offset_confirm_evaluations);
      verdict(dv, drift_candidate, fit.joint >= 0 ? fit.joint : joint, models::FaultKind::drift,
              std::clamp(std::round(fit.units_per_c * 100) / 100, -2.0, 2.0), true, conf, e, sequence,
              config_.offset_confirm_evaluations);
    }
  }
}

// One leg's mean residual on an axis against the other leg's: an offset's signature is a
// residual on this leg only (one both share is a floor, the IMU, a push; both large, feet
// not flat).
bool Detector::offset_pattern(double mine, double theirs) const noexcept {
  return std::abs(mine) >= config_.offset_tilt_rad && std::abs(theirs) <= config_.offset_other_leg_ratio * std::abs(mine) &&
         std::abs(theirs) <= config_.offset_other_leg_rad;
}

void Detector::forget_all() noexcept { forget_requested_.store(true, std::memory_order_release); }

void Detector::expect_tilt(const TiltProfile& profile) noexcept {
  tilt_.expect(profile);
  rebaseline_requested_.store(true, std::memory_order_release);
}

// The simulated profile is the gait's from the start pose on a simulated body; a gait
// swapped in mid-walk, on the robot's real body, can stand differently (a recovery
// stander for a locked knee leaned on a foot edge the simulation did not show, and was
// diagnosed an ankle offset). Its measured mean residual becomes part of the expectation,
// and the tilt history starts again.
void Detector::finish_baseline() noexcept {
  std::array<bool, hal::kMaxFeet * 2> correct{};
  for (int k = 0; k < hal::kMaxFeet * 2; ++k) {
    correct[k] = !offset_verdicts_[k].diagnosed && !drift_verdicts_[k].diagnosed;
    if (!offset_verdicts_[k].diagnosed) offset_verdicts_[k].hits = 0;
    if (!drift_verdicts_[k].diagnosed) drift_verdicts_[k].hits = 0;
  }
  tilt_.finish_baseline(correct);
  tilt_onset_.fill(-1);
}

void Detector::observe(const hal::Frame& frame, const hal::Command& last_command) noexcept {
  const int w = config_.window_ticks;
  if (forget_requested_.exchange(false, std::memory_order_acq_rel)) {
    for (auto* list : {&joint_verdicts_, &dead_verdicts_, &noise_verdicts_})
      for (Verdict& v : *list) v = Verdict{};
    offset_verdicts_ = {};
    drift_verdicts_ = {};
    tilt_onset_.fill(-1);
  }
  if (rebaseline_requested_.exchange(false, std::memory_order_acq_rel) && config_.tilt_baseline_ticks > 0) {
    baseline_from_ = observed_ + static_cast<std::uint64_t>(config_.tilt_settle_ticks);
    baseline_until_ = baseline_from_ + static_cast<std::uint64_t>(config_.tilt_baseline_ticks);
    tilt_.begin_baseline();
  }
  if (gait_changed_.exchange(false, std::memory_order_acq_rel)) gait_ticks_ = 0;
  gait_ticks_ = std::min(gait_ticks_ + 1, 1 << 30);
  torque_on_ticks_ = last_command.torque_enabled ? std::min(torque_on_ticks_ + 1, 1 << 30) : 0;
  joints_.record(frame, last_command);

  // frozen channels: bit-identical readings in a row
  const auto track = [&](int channel, double value) {
    if (channel < 0) return;
    Channel& c = frozen_[channel];
    c.same = value == c.last ? c.same + 1 : 0;
    c.last = value;
  };
  for (int j = 0; j < hal::kJointCount; ++j) {
    const int p = position_channel_[j];
    if (p < 0) continue;
    track(p, frame.joints[j].position_units);
    track(p + 1, frame.joints[j].load);
    track(p + 2, frame.joints[j].temperature_c);
  }
  if (frame.imu.present && imu_channel_ >= 0) track(imu_channel_, frame.imu.orientation[0]);

  const bool upright = !frame.imu.present || (std::abs(frame.imu.orientation[0]) < config_.upright_tilt_rad &&
                                              std::abs(frame.imu.orientation[1]) < config_.upright_tilt_rad);
  upright_ticks_ = upright ? upright_ticks_ + 1 : 0;
  tilt_.observe(frame, config_.detect_offset && upright && upright_ticks_ >= config_.tilt_upright_settle_ticks,
                observed_ >= baseline_from_ && baselining());

  ++observed_;
  if (baseline_until_ > 0 && observed_ == baseline_until_) finish_baseline();
  if (++since_judgement_ >= config_.evaluate_every && joints_.filled() >= w && observed_ >= 2 * static_cast<std::uint64_t>(w)) {
    since_judgement_ = 0;
    judge(frame.sequence);
  }
}

void Detector::judge(std::uint64_t sequence) noexcept {
  judgements_.fetch_add(1, std::memory_order_relaxed);
  const bool settled = upright_ticks_ >= config_.upright_settle_ticks && gait_ticks_ >= config_.gait_settle_ticks;
  std::array<Evidence, hal::kJointCount> evidence;
  int not_following_joints = 0;
  // A servo that shut its torque off in the window (an overload or other shutdown on the
  // bus, rebooted by the HAL) strains the others while it is off and its own loads are
  // not those of a servo under torque: weak is judged on no joint then (seen through the
  // bus: a locked knee's overload shutdowns read as a weak knee and a weak hip).
  int shut_down_joints = 0;
  std::uint32_t overheated = 0;
  for (int j = 0; j < hal::kJointCount; ++j) {
    evidence[j] = joints_.evidence(j);
    const Evidence& e = evidence[j];
    not_following_joints += e.command_range_units >= config_.moving_command_units &&
                            e.tracking_error_units >= config_.tracking_error_units &&
                            (e.mean_abs_load < config_.limp_load || e.reading_range_units < config_.locked_range_units);
    shut_down_joints += (e.error_flags & hal::kJointTorqueOff) != 0;
  }
  // A leg whose joints are not where their readings say (a tilt residual, the signature
  // of an offset) strains its servos and the others' as a weak one would: weak is not
  // judged then.
  bool tilted = false;
  for (int f = 0; f < tilt_.legs() && config_.detect_offset; ++f) {
    const TiltResidual t = tilt_.residual(f);
    for (int g = 0; g < tilt_.legs(); ++g) {
      if (g == f) continue;
      const TiltResidual o = tilt_.residual(g);
      for (const auto& [mine, theirs] : {std::pair{t.roll, o.roll}, std::pair{t.pitch, o.pitch}})
        tilted |= t.ticks >= config_.tilt_min_stance_ticks && offset_pattern(mine, theirs);
    }
  }
  for (int j = 0; j < hal::kJointCount; ++j) {
    Evidence& e = evidence[j];
    const int p = position_channel_[j];
    const bool position_dead = p >= 0 && frozen_[p].present && frozen_[p].same >= config_.frozen_ticks;

    // sensor faults of this joint's channels
    for (int c = 0; p >= 0 && c < 3; ++c) {
      const Channel& ch = frozen_[p + c];
      if (!ch.present) continue;
      Evidence de = e;
      de.frozen_ticks = ch.same;
      verdict(dead_verdicts_[p + c], ch.same >= config_.frozen_ticks, p + c, models::FaultKind::sensor_dead, 0,
              false, confidence_of(ch.same, config_.frozen_ticks), de, sequence, config_.confirm_evaluations);
    }
    const double noise_threshold = std::max(config_.noise_factor * position_sigma_[j], config_.noise_min_units);
    const bool noisy = !position_dead && e.noise_sigma > noise_threshold;
    verdict(noise_verdicts_[j], noisy, p, models::FaultKind::sensor_noise, std::round(e.noise_sigma * 100) / 100,
            true, confidence_of(e.noise_sigma, noise_threshold), e, sequence, config_.confirm_evaluations);

    // joint faults: the joint does not follow a command that moves (a noisy or dead
    // reading says nothing about the joint)
    const bool judged = !position_dead && !noisy && e.command_range_units >= config_.moving_command_units;
    const bool not_following = judged && e.tracking_error_units >= config_.tracking_error_units;
    // A locked joint the controller commands near where it is stuck pushes little: low
    // load alone does not make it limp; a limp one moves (seen after a recovery genome
    // was deployed for a locked knee: diagnosed limp, and recovered for the wrong body).
    const bool still = e.reading_range_units < config_.locked_range_units;
    const bool was_locked = joint_verdicts_[j * kJointKinds + 1].diagnosed;
    // A held command far from the reading with no load is limp too (the fallback's stand
    // pose on a limp knee: the robot falls at each step and is held standing in between).
    // Not locked: a healthy joint blocked by the floor while the robot is down looks so.
    const bool limp_held = !position_dead && !noisy && torque_on_ticks_ >= config_.window_ticks &&
                           e.command_range_units < config_.moving_command_units &&
                           e.tracking_error_units >= 2 * config_.tracking_error_units;
    // A servo that reports its thermal shutdown says itself why it does not follow: it is
    // limp until it cools, and then works again; no fault of the body (seen in the daemon:
    // a recovery genome that loaded a hip for minutes, hip_pitch_r:limp, and the daemon
    // kept the damaged body's genome long after the servo was back). Neither a new
    // diagnosis nor a clearing while it reports so.
    const bool hot = (e.error_flags & hal::kJointOverheated) != 0;
    overheated |= hot ? 1u << j : 0u;
    const bool limp = !hot && (not_following || limp_held) && e.mean_abs_load < config_.limp_load &&
                      !(was_locked && still);
    const bool locked = !hot && not_following && !limp && still;
    const bool weak = !hot && judged && settled && !limp && !locked && not_following_joints == 0 &&
                      shut_down_joints == 0 && !tilted &&
                      e.reading_range_units >= config_.locked_range_units &&
                      e.saturated_fraction >= config_.weak_saturated_fraction;
    const double conf = weak ? confidence_of(e.saturated_fraction, config_.weak_saturated_fraction)
                             : confidence_of(e.tracking_error_units, config_.tracking_error_units);
    const double mean_reading = joints_.mean_reading(j);
    const models::Joint& joint = model_->joints[j];
    const double lo = std::min(joint.units_of(joint.lo), joint.units_of(joint.hi));
    const double hi = std::max(joint.units_of(joint.lo), joint.units_of(joint.hi));
    const double lock_units = std::clamp(std::round(mean_reading), std::ceil(lo), std::floor(hi));
    // A weak servo reaches about the share of its demand that its torque allows; without
    // a torque sensor the factor is a coarse estimate (docs/daemon.md).
    const double weak_factor = std::clamp(std::round(10 * (1.0 - e.saturated_fraction)) / 10, 0.1, 0.9);
    const bool keep = !limp && !locked && !weak;  // an earlier joint diagnosis needs health to clear
    // Health is shown only by following a command that moves: a controller that leaves
    // a broken joint alone proves nothing, and the diagnosis stays.
    const bool healthy = judged && e.tracking_error_units < 0.5 * config_.tracking_error_units &&
                         e.saturated_fraction < 0.5 * config_.weak_saturated_fraction;
    for (int k = 0; k < kJointKinds; ++k) {
      Verdict& v = joint_verdicts_[j * kJointKinds + k];
      const bool candidate = k == 0 ? limp : k == 1 ? locked : weak;
      // a diagnosed fault is kept until the joint shows it is healthy
      const bool hold = v.diagnosed && !candidate && ((keep && !healthy) || hot);
      const int confirm = k == 2 ? config_.weak_confirm_evaluations : config_.confirm_evaluations;
      // One joint is one of limp, locked, weak: a diagnosis about to be made supersedes
      // one of another kind (limp, then locked once the servo is seen pushing), cleared
      // first, rather than both standing until the older one clears by itself.
      if (candidate && v.would_diagnose(confirm))
        for (int other = 0; other < kJointKinds; ++other) {
          Verdict& o = joint_verdicts_[j * kJointKinds + other];
          if (other == k || !o.diagnosed) continue;
          o = Verdict{};
          push({DetectorEvent::Type::cleared, j, kJointKind[other], 0, false, 0, sequence, e});
        }
      verdict(v, candidate || hold, j, kJointKind[k], k == 1 ? lock_units : weak_factor, k != 0, conf, e, sequence,
              confirm);
    }
  }
  // offset / drift: not on a leg with a joint that does not follow or a sensor that
  // lies (their readings break the tilt prediction), nor while the IMU is frozen.
  std::array<bool, hal::kJointCount> busy{};
  for (int j = 0; j < hal::kJointCount; ++j) {
    const int p = position_channel_[j];
    busy[j] = (p >= 0 && dead_verdicts_[p].pending()) || noise_verdicts_[j].pending() || ((overheated >> j) & 1u) != 0;
    for (int k = 0; k < 2; ++k)  // limp, locked (weak does not break the prediction)
      busy[j] = busy[j] || joint_verdicts_[j * kJointKinds + k].pending();
  }
  overheated_.store(overheated, std::memory_order_relaxed);
  const bool imu_frozen = imu_channel_ >= 0 && frozen_[imu_channel_].present &&
                          frozen_[imu_channel_].same >= config_.frozen_ticks / 2;
  if (!imu_frozen) judge_offsets(sequence, busy, evidence);

  if (imu_channel_ >= 0 && frozen_[imu_channel_].present) {
    Evidence e;
    e.frozen_ticks = frozen_[imu_channel_].same;
    verdict(dead_verdicts_[imu_channel_], e.frozen_ticks >= config_.frozen_ticks, imu_channel_,
            models::FaultKind::sensor_dead, 0, false, confidence_of(e.frozen_ticks, config_.frozen_ticks), e, sequence,
            config_.confirm_evaluations);
  }
}

void Detector::verdict(Verdict& v, bool candidate, int target, models::FaultKind kind, double param, bool has_param,
                       double confidence, const Evidence& evidence, std::uint64_t sequence, int confirm) noexcept {
  if (target < 0) return;
  switch (v.update(candidate, target, confirm, config_.clear_evaluations)) {
    case Verdict::Change::diagnosed:
      push({DetectorEvent::Type::diagnosed, target, kind, param, has_param, confidence, sequence, evidence});
      break;
    case Verdict::Change::cleared:
      push({DetectorEvent::Type::cleared, v.target, kind, 0, false, 0, sequence, evidence});
      break;
    case Verdict::Change::none:
      break;
  }
}

void Detector::push(const DetectorEvent& event) noexcept {
  const std::size_t head = ring_head_.load(std::memory_order_relaxed);
  if (head - ring_tail_.load(std::memory_order_acquire) >= kRing) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  ring_[head % kRing] = event;
  ring_head_.store(head + 1, std::memory_order_release);
  wakeup_.notify();
}

std::vector<DetectorEvent> Detector::take_events() {
  std::vector<DetectorEvent> out;
  std::size_t tail = ring_tail_.load(std::memory_order_relaxed);
  const std::size_t head = ring_head_.load(std::memory_order_acquire);
  for (; tail != head; ++tail) out.push_back(ring_[tail % kRing]);
  ring_tail_.store(tail, std::memory_order_release);
  return out;
}

models::Fault Detector::fault_of(const DetectorEvent& event) const {
  models::Fault f;
  f.kind = event.kind;
  if (models::is_sensor_fault(event.kind)) {
    f.target = channels_.at(event.target).name;
    if (event.kind == models::FaultKind::sensor_noise) f.params = {std::max(event.param, 0.01)};
  } else {
    f.target = model_->joints.at(event.target).name;
    if (event.has_param) f.params = {event.param};
  }
  return f;
}

std::string Detector::evidence_json(const DetectorEvent& event) const {
  const Evidence& e = event.evidence;
  return nlohmann::json{{"tracking_error_units", e.tracking_error_units},
                        {"command_range_units", e.command_range_units},
                        {"reading_range_units", e.reading_range_units},
                        {"mean_abs_load", e.mean_abs_load},
                        {"saturated_fraction", e.saturated_fraction},
                        {"noise_sigma", e.noise_sigma},
                        {"frozen_ticks", e.frozen_ticks},
                        {"error_flags", e.error_flags},
                        {"tilt_residual_rad", e.tilt_residual_rad},
                        {"other_leg_residual_rad", e.other_leg_residual_rad},
                        {"stance_ticks", e.stance_ticks},
                        {"temperature_rise_c", e.temperature_rise_c},
                        {"drift_r2", e.drift_r2},
                        {"frame_sequence", event.frame_sequence},
                        {"confidence", event.confidence}}
      .dump();
}

}  // namespace regait::daemon
