#include "daemon/tilt_estimate.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace regait::daemon {

namespace {

// The torso's roll and pitch (robot frame, as the IMU reports them) when `chain`'s foot
// is flat on level ground, from the joint angles the servos report.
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

TiltEstimate::TiltEstimate(const models::RobotModel& model, int window_blocks, double max_rate_rad_s,
                           int min_stance_ticks)
    : model_(&model), window_blocks_(window_blocks), max_rate_(max_rate_rad_s), min_stance_ticks_(min_stance_ticks) {
  if (window_blocks < 2 || window_blocks > kBlocks)
    throw std::invalid_argument("detector.tilt_window_ticks must be 2..64 judgement periods");
  // The leg chains: from each foot up to the body the IMU sits on (the torso), for the
  // tilt prediction. A foot whose chain does not reach the IMU's body is not used.
  for (int j = 0; j < hal::kJointCount && j < static_cast<int>(model.joints.size()); ++j)
    for (int k = 0; k < 3; ++k) axis_[j][k] = model.joints[j].axis[k];
  const int imu_body = model.sensors.imu ? model.sensors.imu->body : -1;
  for (std::size_t b = 0; b < model.bodies.size() && chain_count_ < hal::kMaxFeet; ++b) {
    if (!model.bodies[b].is_foot) continue;
    LegChain chain;
    std::array<int, kMaxChain> up{};
    int n = 0;
    int body = static_cast<int>(b);
    bool ok = true;
    while (body != imu_body && ok) {
      int joint = -1;
      for (int j = 0; j < hal::kJointCount; ++j)
        if (model.joints[j].child == body) joint = j;
      if (joint < 0 || n >= kMaxChain) ok = false;
      else {
        up[n++] = joint;
        body = model.joints[joint].parent;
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
}

bool TiltEstimate::on_axis(int joint, int axis) const noexcept {
  return axis == 0 ? std::abs(axis_[joint][1]) > 0.9 : std::abs(axis_[joint][0]) > 0.9;
}

void TiltEstimate::expect(const TiltProfile& profile) noexcept {
  for (int f = 0; f < hal::kMaxFeet; ++f) {
    expected_[f * 2].store(profile.roll[f], std::memory_order_relaxed);
    expected_[f * 2 + 1].store(profile.pitch[f], std::memory_order_relaxed);
  }
}

void TiltEstimate::observe(const hal::Frame& frame, bool flat, bool baseline) noexcept {
  for (int j = 0; j < hal::kJointCount; ++j) temperature_sum_[j] += frame.joints[j].temperature_c;
  ++temperature_count_;
  if (!flat || !frame.imu.present) return;
  // a robot that rotates fast (falling, stumbling) is not standing on a flat foot
  if (std::abs(frame.imu.rate[0]) > max_rate_ || std::abs(frame.imu.rate[1]) > max_rate_) return;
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
  const double dr = frame.imu.orientation[0] - pred[0] - expected_[stance * 2].load(std::memory_order_relaxed) -
                    correction_[stance * 2];
  const double dp = frame.imu.orientation[1] - pred[1] - expected_[stance * 2 + 1].load(std::memory_order_relaxed) -
                    correction_[stance * 2 + 1];
  if (baseline) {
    baseline_sum_[stance * 2] += dr;
    baseline_sum_[stance * 2 + 1] += dp;
    ++baseline_count_[stance];
  }
  now_.roll[stance] += dr;
  now_.pitch[stance] += dp;
  now_.roll2[stance] += dr * dr;
  now_.pitch2[stance] += dp * dp;
  ++now_.count[stance];
}

void TiltEstimate::close_block() noexcept {
  blocks_[head_] = now_;
  now_ = Block{};
  head_ = (head_ + 1) % kBlocks;
  filled_ = std::min(filled_ + 1, kBlocks);
  // drift history: one epoch per tilt window
  if (++drift_since_ < window_blocks_ || temperature_count_ == 0) return;
  drift_since_ = 0;
  DriftEpoch& e = drift_epochs_[drift_head_];
  ++drift_epoch_id_;
  for (int j = 0; j < hal::kJointCount; ++j) e.temperature[j] = temperature_sum_[j] / temperature_count_;
  for (int f = 0; f < chain_count_; ++f) {
    const TiltResidual r = residual(f);
    for (int a = 0; a < 2; ++a) {
      e.valid[f][a] = r.ticks >= min_stance_ticks_;
      e.residual_rad[f][a] = a == 0 ? r.roll : r.pitch;
    }
  }
  drift_head_ = (drift_head_ + 1) % kDriftEpochs;
  drift_filled_ = std::min(drift_filled_ + 1, kDriftEpochs);
  temperature_sum_ = {};
  temperature_count_ = 0;
}

TiltResidual TiltEstimate::residual(int foot) const noexcept {
  TiltResidual t;
  if (foot < 0 || foot >= chain_count_) return t;
  const int blocks = std::min(filled_, window_blocks_);
  for (int k = 0; k < blocks; ++k) {
    const Block& b = blocks_[(head_ + kBlocks - 1 - k) % kBlocks];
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

void TiltEstimate::begin_baseline() noexcept {
  baseline_sum_ = {};
  baseline_count_ = {};
  correction_ = {};
}

void TiltEstimate::finish_baseline(const std::array<bool, hal::kMaxFeet * 2>& correct) noexcept {
  for (int f = 0; f < chain_count_; ++f)
    for (int a = 0; a < 2; ++a) {
      const int k = f * 2 + a;
      if (correct[k] && baseline_count_[f] >= min_stance_ticks_) correction_[k] = baseline_sum_[k] / baseline_count_[f];
    }
  now_ = {};
  blocks_ = {};
  filled_ = 0;
  drift_filled_ = 0;
}

double TiltEstimate::offset_units_of(int joint, int axis, double residual_rad) const noexcept {
  // The joint is off by d units: it turns d * direction * rad_per_unit further than its
  // reading, so with the foot flat the torso turns that much the other way about the
  // joint's axis. Robot-frame roll is about -y (world), pitch about +x.
  const models::Joint& j = model_->joints[joint];
  const double along = axis == 0 ? -axis_[joint][1] : axis_[joint][0];
  const double per_unit = j.servo.direction * j.servo.rad_per_unit * along;
  return std::abs(per_unit) > 1e-12 ? -residual_rad / per_unit : 0.0;
}

// Two hypotheses of one shape: the residual is 0 (the gait's own, profile subtracted)
// until some epoch s, then either a constant c (an offset: a step) or b (T_j - ambient)
// for one of the chain's servos j on the axis (a drift: through the origin of the
// temperature rise, so a drift that appears on a servo already warm steps as well, then
// climbs). Each is fitted by least squares at every s; the drift's r2 is the share of the
// step's unexplained residual that the ramp explains: 1 - sse_ramp / sse_step.
TiltEstimate::DriftFit TiltEstimate::fit_drift(int foot, int axis) const noexcept {
  const LegChain& c = chains_[foot];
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

}  // namespace regait::daemon
