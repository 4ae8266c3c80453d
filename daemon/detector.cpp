#include "daemon/detector.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "models/faults.hpp"

namespace regait::daemon {

namespace {

constexpr double kSaturatedLoad = 0.95;
constexpr models::FaultKind kJointKind[3] = {models::FaultKind::limp, models::FaultKind::locked,
                                             models::FaultKind::weak};

double confidence_of(double measure, double threshold) noexcept {
  // 0.5 at the threshold, approaching 1 as the measure grows past it.
  if (!(threshold > 0)) return 0.9;
  const double r = measure / threshold;
  return std::clamp(1.0 - 0.5 / std::max(r, 1.0), 0.5, 0.99);
}

}  // namespace

Detector::Detector(std::shared_ptr<const models::RobotModel> model, DetectorConfig config)
    : model_(std::move(model)), config_(config), channels_(models::sensor_channels(*model_)) {
  if (config_.window_ticks < 8 || config_.window_ticks > kMaxWindow)
    throw std::invalid_argument("detector.window_ticks must be 8.." + std::to_string(kMaxWindow));
  if (config_.evaluate_every < 1) throw std::invalid_argument("detector.evaluate_every must be >= 1");
  for (int j = 0; j < hal::kJointCount; ++j) {
    const std::string& name = model_->joints[j].name;
    position_channel_[j] = models::channel_index(channels_, name + ".position");
    position_sigma_[j] = model_->joints[j].servo.position_noise_units;
    const models::Joint& joint = model_->joints[j];
    range_lo_[j] = std::min(joint.units_of(joint.lo), joint.units_of(joint.hi));
    range_hi_[j] = std::max(joint.units_of(joint.lo), joint.units_of(joint.hi));
  }
  imu_channel_ = models::channel_index(channels_, "imu.orientation");
  windows_.resize(hal::kJointCount);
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
}

void Detector::forget_all() noexcept { forget_requested_.store(true, std::memory_order_release); }

void Detector::observe(const hal::Frame& frame, const hal::Command& last_command) noexcept {
  const int w = config_.window_ticks;
  if (forget_requested_.exchange(false, std::memory_order_acq_rel)) {
    for (auto* list : {&joint_verdicts_, &dead_verdicts_, &noise_verdicts_})
      for (Verdict& v : *list) v = Verdict{};
  }
  for (int j = 0; j < hal::kJointCount; ++j) {
    JointWindow& win = windows_[j];
    win.reading[head_] = frame.joints[j].position_units;
    // The joint cannot go past its stops: a command beyond them is tracked at the stop.
    win.command[head_] = std::clamp(static_cast<double>(last_command.targets[j]), range_lo_[j], range_hi_[j]);
    win.load[head_] = frame.joints[j].load;
    win.errors[head_] = frame.joints[j].errors;
  }
  head_ = (head_ + 1) % w;
  filled_ = std::min(filled_ + 1, w);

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

  ++observed_;
  if (++since_judgement_ >= config_.evaluate_every && filled_ >= w && observed_ >= 2 * static_cast<std::uint64_t>(w)) {
    since_judgement_ = 0;
    judge(frame.sequence);
  }
}

Evidence Detector::evidence_of(int joint) const noexcept {
  const JointWindow& win = windows_[joint];
  const int n = filled_;
  Evidence e;
  double rmin = 1e300, rmax = -1e300, cmin = 1e300, cmax = -1e300;
  double err = 0, load = 0;
  int d2_count = 0;
  int saturated = 0;
  // oldest first
  for (int k = 0; k < n; ++k) {
    const int i = (head_ + k) % config_.window_ticks;
    const double r = win.reading[i], c = win.command[i];
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
    cmin = std::min(cmin, c);
    cmax = std::max(cmax, c);
    err += std::abs(r - c);
    load += std::abs(win.load[i]);
    saturated += std::abs(win.load[i]) >= kSaturatedLoad;
    e.error_flags |= win.errors[i];
    if (k >= 2) {
      const int i1 = (i + config_.window_ticks - 1) % config_.window_ticks;
      const int i2 = (i + config_.window_ticks - 2) % config_.window_ticks;
      win.scratch[d2_count++] = std::abs(r - 2 * win.reading[i1] + win.reading[i2]);
    }
  }
  e.tracking_error_units = err / n;
  e.command_range_units = cmax - cmin;
  e.reading_range_units = rmax - rmin;
  e.mean_abs_load = load / n;
  e.saturated_fraction = static_cast<double>(saturated) / n;
  // White noise of sigma s gives second differences of sigma sqrt(6) s, whose absolute
  // values have the median 0.6745 sqrt(6) s.
  if (d2_count > 0) {
    auto* mid = win.scratch.data() + d2_count / 2;
    std::nth_element(win.scratch.data(), mid, win.scratch.data() + d2_count);
    e.noise_sigma = *mid / (0.6745 * std::sqrt(6.0));
  }
  return e;
}

void Detector::judge(std::uint64_t sequence) noexcept {
  judgements_.fetch_add(1, std::memory_order_relaxed);
  const bool settled = upright_ticks_ >= config_.upright_settle_ticks;
  std::array<Evidence, hal::kJointCount> evidence;
  int not_following_joints = 0;
  for (int j = 0; j < hal::kJointCount; ++j) {
    evidence[j] = evidence_of(j);
    const Evidence& e = evidence[j];
    not_following_joints += e.command_range_units >= config_.moving_command_units &&
                            e.tracking_error_units >= config_.tracking_error_units &&
                            (e.mean_abs_load < config_.limp_load || e.reading_range_units < config_.locked_range_units);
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
    const bool limp = not_following && e.mean_abs_load < config_.limp_load;
    const bool locked = not_following && !limp && e.reading_range_units < config_.locked_range_units;
    const bool weak = judged && settled && !limp && !locked && not_following_joints == 0 &&
                      e.reading_range_units >= config_.locked_range_units &&
                      e.saturated_fraction >= config_.weak_saturated_fraction;
    const double conf = weak ? confidence_of(e.saturated_fraction, config_.weak_saturated_fraction)
                             : confidence_of(e.tracking_error_units, config_.tracking_error_units);
    double mean_reading = 0;
    for (int k = 0; k < filled_; ++k) mean_reading += windows_[j].reading[k];
    mean_reading /= std::max(filled_, 1);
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
      const bool hold = v.diagnosed && !candidate && (keep && !healthy);
      verdict(v, candidate || hold, j, kJointKind[k], k == 1 ? lock_units : weak_factor, k != 0, conf, e, sequence,
              k == 2 ? config_.weak_confirm_evaluations : config_.confirm_evaluations);
    }
  }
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
  if (candidate) {
    v.misses = 0;
    if (!v.diagnosed && ++v.hits >= confirm) {
      v.diagnosed = true;
      push({DetectorEvent::Type::diagnosed, target, kind, param, has_param, confidence, sequence, evidence});
    }
  } else {
    v.hits = 0;
    if (v.diagnosed && ++v.misses >= config_.clear_evaluations) {
      v.diagnosed = false;
      v.misses = 0;
      push({DetectorEvent::Type::cleared, target, kind, 0, false, 0, sequence, evidence});
    }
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
                        {"frame_sequence", event.frame_sequence},
                        {"confidence", event.confidence}}
      .dump();
}

}  // namespace regait::daemon
