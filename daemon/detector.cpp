#include "daemon/detector.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "models/faults.hpp"

namespace regait::daemon {

namespace {

constexpr models::FaultKind kJointKind[3] = {models::FaultKind::limp, models::FaultKind::locked,
                                             models::FaultKind::weak};

}  // namespace

Detector::Detector(std::shared_ptr<const models::RobotModel> model, DetectorConfig config)
    : model_(std::move(model)),
      config_(config),
      channels_(models::sensor_channels(*model_)),
      joints_(*model_, config_.window_ticks, config_.max_lag_ticks) {
  if (config_.evaluate_every < 1) throw std::invalid_argument("detector.evaluate_every must be >= 1");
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

  // The leg chains: from each foot up to the body the IMU sits on (the torso), for the
  // tilt prediction. A foot whose chain does not reach the IMU's body is not used.
  if (config_.tilt_window_ticks < 2 * config_.evaluate_every ||
      config_.tilt_window_ticks > kTiltBlocks * config_.evaluate_every)
    throw std::invalid_argument("detector.tilt_window_ticks must be 2..64 judgement periods");
  for (int j = 0; j < hal::kJointCount && j < static_cast<int>(model_->joints.size()); ++j)
    for (int k = 0; k < 3; ++k) axis_[j][k] = model_->joints[j].axis[k];
  const int imu_body = model_->sensors.imu ? model_->sensors.imu->body : -1;
  for (std::size_t b = 0; b < model_->bodies.size() && chain_count_ < hal::kMaxFeet; ++b) {
    if (!model_->bodies[b].is_foot) continue;
    LegChain chain;
    std::array<int, kMaxChain> up{};
    int n = 0;
    int body = static_cast<int>(b);
    bool ok = true;
    while (body != imu_body && ok) {
      int joint = -1;
      for (int j = 0; j < hal::kJointCount; ++j)
        if (model_->joints[j].child == body) joint = j;
      if (joint < 0 || n >= kMaxChain) ok = false;
      else {
        up[n++] = joint;
        body = model_->joints[joint].parent;
      }
    }
    const int foot = chain_count_++;
    if (!ok || imu_body < 0) continue;  // n stays 0: the foot is not judged
    chain.n = n;
    for (int k = 0; k < n; ++k) chain.joints[k] = up[n - 1 - k];  // torso first
    // The residual of an axis is reported on the chain's joint nearest the foot that
    // turns about it (the chain's joints are indistinguishable by the torso's attitude).
    for (int k = 0; k < n; ++k) {
      const auto& a = axis_[chain.joints[k]];
      if (std::abs(a[1]) > 0.9) chain.roll_joint = chain.joints[k];
      if (std::abs(a[0]) > 0.9) chain.pitch_joint = chain.joints[k];
    }
    chains_[foot] = chain;
  }
  tilt_onset_.fill(-1);
}

// The torso's roll and pitch (robot frame, as the IMU reports them) when `chain`'s foot
// is flat on level ground, from the joint angles the servos report.
namespace {
std::array<double, 2> predicted_tilt(const int* joints, int n,
                                     const std::array<std::array<double, 3>, hal::kJointCount>& axes,
                                     const std::array<double, hal::kJointCount>& angles) noexcept {
  // foot = torso * R(a1, q1) * ... * R(an, qn) with the foot flat: torso = (prod)^T, up to yaw
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  for (int k = 0; k < n; ++k) {
    const int j = joints[k];
    m = m * Eigen::AngleAxisd(angles[j], Eigen::Vector3d(axes[j][0], axes[j][1], axes[j][2])).toRotationMatrix();
  }
  Eigen::Matrix3d p;
  p << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // world -> robot axes (forward -y, left +x, up +z)
  const Eigen::Matrix3d rot = p * m.transpose() * p.transpose();
  return {std::atan2(rot(2, 1), rot(2, 2)), std::asin(std::clamp(-rot(2, 0), -1.0, 1.0))};
}
}  // namespace

void Detector::observe_tilt(const hal::Frame& frame, bool upright) noexcept {
  for (int j = 0; j < hal::kJointCount; ++j) temperature_sum_[j] += frame.joints[j].temperature_c;
  ++temperature_count_;
  if (!config_.detect_offset || !frame.imu.present || !upright) return;
  // a robot that rotates fast (falling, stumbling) is not standing on a flat foot
  if (std::abs(frame.imu.rate[0]) > config_.tilt_max_rate || std::abs(frame.imu.rate[1]) > config_.tilt_max_rate) return;
  int stance = -1, contacts = 0;
  for (int f = 0; f < frame.foot_count && f < chain_count_; ++f)
    if (frame.foot_contact[f]) {
      ++contacts;
      stance = f;
    }
  if (contacts != 1 || chains_[stance].n == 0) return;
  std::array<double, hal::kJointCount> angles{};
  for (int j = 0; j < hal::kJointCount; ++j) angles[j] = model_->joints[j].angle_of(frame.joints[j].position_units);
  const LegChain& c = chains_[stance];
  const auto pred = predicted_tilt(c.joints.data(), c.n, axis_, angles);
  const double dr = frame.imu.orientation[0] - pred[0] - expected_tilt_[stance * 2].load(std::memory_order_relaxed) -
                    tilt_correction_[stance * 2];
  const double dp = frame.imu.orientation[1] - pred[1] - expected_tilt_[stance * 2 + 1].load(std::memory_order_relaxed) -
                    tilt_correction_[stance * 2 + 1];
  if (observed_ >= baseline_from_ && baselining()) {
    baseline_sum_[stance * 2] += dr;
    baseline_sum_[stance * 2 + 1] += dp;
    ++baseline_count_[stance];
  }
  tilt_now_.roll[stance] += dr;
  tilt_now_.pitch[stance] += dp;
  tilt_now_.roll2[stance] += dr * dr;
  tilt_now_.pitch2[stance] += dp * dp;
  ++tilt_now_.count[stance];
}

Detector::TiltResidual Detector::tilt_residual(int foot) const noexcept {
  TiltResidual t;
  if (foot < 0 || foot >= chain_count_) return t;
  const int blocks = std::min(tilt_filled_, config_.tilt_window_ticks / config_.evaluate_every);
  for (int k = 0; k < blocks; ++k) {
    const TiltBlock& b = tilt_blocks_[(tilt_head_ + kTiltBlocks - 1 - k) % kTiltBlocks];
    t.roll += b.roll[foot];
    t.pitch += b.pitch[foot];
    t.roll_sd += b.roll2[foot];
    t.pitch_sd += b.pitch2[foot];
    t.ticks += b.count[foot];
  }
  if (t.ticks > 0) {
    t.roll /= t.ticks;
    t.pitch /= t.ticks;
    t.roll_sd = std::sqrt(std::max(0.0, t.roll_sd / t.ticks - t.roll * t.roll));
    t.pitch_sd = std::sqrt(std::max(0.0, t.pitch_sd / t.ticks - t.pitch * t.pitch));
  } else {
    t.roll_sd = t.pitch_sd = 0;
  }
  return t;
}

double Detector::offset_units_of(int joint, int axis, double residual_rad) const noexcept {
  // The joint is off by d units: it turns d * direction * rad_per_unit further than its
  // reading, so with the foot flat the torso turns that much the other way about the
  // joint's axis. Robot-frame roll is about -y (world), pitch about +x.
  const models::Joint& j = model_->joints[joint];
  const double along = axis == 0 ? -axis_[joint][1] : axis_[joint][0];
  const double per_unit = j.servo.direction * j.servo.rad_per_unit * along;
  return std::abs(per_unit) > 1e-12 ? -residual_rad / per_unit : 0.0;
}

void Detector::judge_offsets(std::uint64_t sequence, const std::array<bool, hal::kJointCount>& busy,
                             const std::array<Evidence, hal::kJointCount>& evidence) noexcept {
  tilt_blocks_[tilt_head_] = tilt_now_;
  tilt_now_ = TiltBlock{};
  tilt_head_ = (tilt_head_ + 1) % kTiltBlocks;
  tilt_filled_ = std::min(tilt_filled_ + 1, kTiltBlocks);
  std::array<TiltResidual, hal::kMaxFeet> r{};
  for (int f = 0; f < chain_count_; ++f) r[f] = tilt_residual(f);

  // drift history: one epoch per tilt window
  const int epoch_judgements = config_.tilt_window_ticks / config_.evaluate_every;
  if (++drift_since_ >= epoch_judgements && temperature_count_ > 0) {
    drift_since_ = 0;
    DriftEpoch& e = drift_epochs_[drift_head_];
    ++drift_epoch_id_;
    for (int j = 0; j < hal::kJointCount; ++j) e.temperature[j] = temperature_sum_[j] / temperature_count_;
    for (int f = 0; f < chain_count_; ++f)
      for (int a = 0; a < 2; ++a) {
        e.valid[f][a] = r[f].ticks >= config_.tilt_min_stance_ticks;
        e.residual_rad[f][a] = a == 0 ? r[f].roll : r[f].pitch;
      }
    drift_head_ = (drift_head_ + 1) % kDriftEpochs;
    drift_filled_ = std::min(drift_filled_ + 1, kDriftEpochs);
    temperature_sum_ = {};
    temperature_count_ = 0;
  }
  if (!config_.detect_offset || chain_count_ < 2) return;
  const bool settled = upright_ticks_ >= config_.tilt_upright_settle_ticks;

  for (int f = 0; f < chain_count_; ++f) {
    const LegChain& c = chains_[f];
    if (c.n == 0) continue;
    bool chain_busy = false;  // another fault of this leg explains a residual better
    for (int k = 0; k < c.n; ++k) chain_busy |= busy[c.joints[k]];
    // the other legs, for comparison: a residual every leg shares is not a leg's fault
    // (a tilted floor, an IMU mounted askew, a push)
    int other = -1;
    for (int g = 0; g < chain_count_; ++g)
      if (g != f && chains_[g].n > 0 && (other < 0 || r[g].ticks > r[other].ticks)) other = g;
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
      if (candidate && tilt_onset_[k] < 0) tilt_onset_[k] = static_cast<std::int64_t>(drift_epoch_id_);
      if (healthy && !ov.diagnosed && !dv.diagnosed) tilt_onset_[k] = -1;

      // Offset or drift: over the drift history, is the residual a step (an offset
      // appearing) or a ramp that follows a servo's temperature (a drift)? docs/daemon.md.
      const DriftFit fit = candidate ? fit_drift(c, f, a) : DriftFit{};
      e.drift_r2 = fit.r2;
      e.temperature_rise_c = fit.rise_c;
      const bool telling = fit.joint >= 0 && fit.rise_c >= config_.drift_min_rise_c &&
                           fit.epochs >= config_.drift_min_epochs;
      const bool drift = telling && fit.r2 >= config_.drift_min_r2;
      // A ramp that fits better than a step, but not yet clearly: the offset waits for
      // more epochs (at most drift_decide_epochs since the residual's onset).
      const std::int64_t since_onset =
          tilt_onset_[k] < 0 ? 0 : static_cast<std::int64_t>(drift_epoch_id_) - tilt_onset_[k];
      const bool undecided = !drift && fit.joint >= 0 && fit.rise_c >= config_.drift_min_rise_c && fit.r2 > 0 &&
                             since_onset < config_.drift_decide_epochs;
      const double units = offset_units_of(joint, a, mine);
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

// The servos of `chain` that turn about `axis` (0 roll, 1 pitch).
bool Detector::on_axis(int joint, int axis) const noexcept {
  return axis == 0 ? std::abs(axis_[joint][1]) > 0.9 : std::abs(axis_[joint][0]) > 0.9;
}

// Two hypotheses of one shape: the residual is 0 (the gait's own, profile subtracted)
// until some epoch s, then either a constant c (an offset: a step) or b (T_j - ambient)
// for one of the chain's servos j on the axis (a drift: through the origin of the
// temperature rise, so a drift that appears on a servo already warm steps as well, then
// climbs). Each is fitted by least squares at every s; the drift's r2 is the share of the
// step's unexplained residual that the ramp explains: 1 - sse_ramp / sse_step.
Detector::DriftFit Detector::fit_drift(const LegChain& c, int foot, int axis) const noexcept {
  std::array<double, kDriftEpochs> r{};
  std::array<std::array<double, kDriftEpochs>, kMaxChain> dt{};
  std::array<int, kMaxChain> joints{};
  int m = 0;
  for (int k = 0; k < c.n; ++k)
    if (on_axis(c.joints[k], axis)) joints[m++] = c.joints[k];
  int n = 0;
  const double ambient = model_->world.ambient_c;
  for (int q = 0; q < drift_filled_; ++q) {  // oldest first
    const DriftEpoch& ep = drift_epochs_[(drift_head_ + kDriftEpochs - drift_filled_ + q) % kDriftEpochs];
    if (!ep.valid[foot][axis]) continue;
    r[n] = ep.residual_rad[foot][axis];
    for (int i = 0; i < m; ++i) dt[i][n] = ep.temperature[joints[i]] - ambient;
    ++n;
  }
  DriftFit best;
  if (n < 4 || m == 0) return best;
  // the step, from suffix sums: post = epochs s..n-1, at least 3
  std::array<double, kDriftEpochs + 1> pre_rr{};  // sum of r^2 before s
  for (int q = 0; q < n; ++q) pre_rr[q + 1] = pre_rr[q] + r[q] * r[q];
  double sse_step = 1e300;
  {
    double sr = 0, srr = 0;
    for (int s = n - 1; s >= 0; --s) {
      sr += r[s];
      srr += r[s] * r[s];
      const int post = n - s;
      if (post >= 3) sse_step = std::min(sse_step, pre_rr[s] + srr - sr * sr / post);
    }
  }
  const int reported = axis == 0 ? c.roll_joint : c.pitch_joint;
  std::array<DriftFit, kMaxChain> fits{};
  std::array<double, kMaxChain> sse{};
  for (int i = 0; i < m; ++i) {
    double srd = 0, sdd = 0, srr = 0, dmin = 1e300, dmax = -1e300;
    sse[i] = 1e300;
    for (int s = n - 1; s >= 0; --s) {
      srd += r[s] * dt[i][s];
      sdd += dt[i][s] * dt[i][s];
      srr += r[s] * r[s];
      dmin = std::min(dmin, dt[i][s]);
      dmax = std::max(dmax, dt[i][s]);
      if (n - s < 3 || !(sdd > 0)) continue;
      const double e = pre_rr[s] + srr - srd * srd / sdd;
      if (e < sse[i]) {
        sse[i] = e;
        fits[i] = {joints[i], 0, dmax - dmin, offset_units_of(joints[i], axis, srd / sdd), n - s};
      }
    }
  }
  // The torso cannot tell the chain's joints apart, and the servos of a walking leg heat
  // much alike: the joint the chain's offsets are reported on is named unless another's
  // temperature explains the residual clearly better.
  int pick = -1;
  for (int i = 0; i < m; ++i)
    if (fits[i].joint >= 0 && (pick < 0 || sse[i] < sse[pick])) pick = i;
  for (int i = 0; i < m; ++i)
    if (fits[i].joint == reported && pick >= 0 && sse[i] <= 1.2 * sse[pick]) pick = i;
  if (pick < 0) return best;
  best = fits[pick];
  best.r2 = sse_step > 1e-18 ? 1.0 - sse[pick] / sse_step : 0.0;
  return best;
}

void Detector::forget_all() noexcept { forget_requested_.store(true, std::memory_order_release); }

void Detector::expect_tilt(const TiltProfile& profile) noexcept {
  for (int f = 0; f < hal::kMaxFeet; ++f) {
    expected_tilt_[f * 2].store(profile.roll[f], std::memory_order_relaxed);
    expected_tilt_[f * 2 + 1].store(profile.pitch[f], std::memory_order_relaxed);
  }
  rebaseline_requested_.store(true, std::memory_order_release);
}

// The simulated profile is the gait's from the start pose on a simulated body; a gait
// swapped in mid-walk, on the robot's real body, can stand differently (a recovery
// stander for a locked knee leaned on a foot edge the simulation did not show, and was
// diagnosed an ankle offset). Its measured mean residual becomes part of the expectation,
// and the tilt history starts again.
void Detector::finish_baseline() noexcept {
  for (int f = 0; f < chain_count_; ++f)
    for (int a = 0; a < 2; ++a) {
      const int k = f * 2 + a;
      const bool diagnosed = offset_verdicts_[k].diagnosed || drift_verdicts_[k].diagnosed;
      if (!diagnosed && baseline_count_[f] >= config_.tilt_min_stance_ticks)
        tilt_correction_[k] = baseline_sum_[k] / baseline_count_[f];
      if (!offset_verdicts_[k].diagnosed) offset_verdicts_[k].hits = 0;
      if (!drift_verdicts_[k].diagnosed) drift_verdicts_[k].hits = 0;
    }
  tilt_now_ = {};
  tilt_blocks_ = {};
  tilt_filled_ = 0;
  drift_filled_ = 0;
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
    baseline_sum_ = {};
    baseline_count_ = {};
    tilt_correction_ = {};
  }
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
  observe_tilt(frame, upright && upright_ticks_ >= config_.tilt_upright_settle_ticks);

  ++observed_;
  if (baseline_until_ > 0 && observed_ == baseline_until_) finish_baseline();
  if (++since_judgement_ >= config_.evaluate_every && joints_.filled() >= w && observed_ >= 2 * static_cast<std::uint64_t>(w)) {
    since_judgement_ = 0;
    judge(frame.sequence);
  }
}

void Detector::judge(std::uint64_t sequence) noexcept {
  judgements_.fetch_add(1, std::memory_order_relaxed);
  const bool settled = upright_ticks_ >= config_.upright_settle_ticks;
  std::array<Evidence, hal::kJointCount> evidence;
  int not_following_joints = 0;
  std::uint32_t overheated = 0;
  for (int j = 0; j < hal::kJointCount; ++j) {
    evidence[j] = joints_.evidence(j);
    const Evidence& e = evidence[j];
    not_following_joints += e.command_range_units >= config_.moving_command_units &&
                            e.tracking_error_units >= config_.tracking_error_units &&
                            (e.mean_abs_load < config_.limp_load || e.reading_range_units < config_.locked_range_units);
  }
  // A leg whose joints are not where their readings say (a tilt residual, the signature
  // of an offset) strains its servos and the others' as a weak one would: weak is not
  // judged then.
  bool tilted = false;
  for (int f = 0; f < chain_count_ && config_.detect_offset; ++f) {
    const TiltResidual t = tilt_residual(f);
    for (int g = 0; g < chain_count_; ++g) {
      if (g == f) continue;
      const TiltResidual o = tilt_residual(g);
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
    const bool weak = !hot && judged && settled && !limp && !locked && not_following_joints == 0 && !tilted &&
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
