#include "daemon/offset_probe.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "base/log.hpp"
#include "hal/sim_hal.hpp"
#include "sim/evaluation.hpp"

namespace regait::daemon {

double distance(const StandingSignature& a, const StandingSignature& b) noexcept {
  double sum = 0;
  for (int i = 0; i < kSignatureSize; ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(sum);
}

void SignatureMeter::observe(const hal::Frame& frame, const hal::Command&) noexcept {
  sum_[0] += frame.imu.orientation[0];
  sum_[1] += frame.imu.orientation[1];
  for (int j = 0; j < hal::kJointCount; ++j) sum_[2 + j] += frame.joints[j].load;
  for (int f = 0; f < frame.foot_count && f < hal::kMaxFeet; ++f)
    sum_[2 + hal::kJointCount + f] += frame.foot_contact[static_cast<std::size_t>(f)] ? 1.0 : 0.0;
  ++frames_;
}

void SignatureMeter::reset() noexcept {
  sum_ = {};
  frames_ = 0;
}

StandingSignature SignatureMeter::signature() const noexcept {
  StandingSignature mean{};
  if (frames_ == 0) return mean;
  for (int i = 0; i < kSignatureSize; ++i) mean[i] = sum_[i] / frames_;
  return mean;
}

void TipMeter::observe(const hal::Frame& frame, const hal::Command& last_command) noexcept {
  if (done() || !frame.imu.present) return;
  const bool upright = cos_tilt(frame.imu) > std::cos(kUprightTiltRad);
  if (!upright) was_down_ = true;
  if (upright && was_down_) recording_ = true;
  if (recording_) meter_.observe(frame, last_command);
}

void validate(const OffsetProbeConfig& c) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("offset probe: " + what); };
  if (c.settle_ticks < 1) fail("settle_ticks must be at least 1");
  if (c.measure_ticks < 1) fail("measure_ticks must be at least 1");
  if (c.max_units < 1 || c.max_units > 64) fail("max_units must be 1..64");
  if (c.coarse_step < 1 || c.coarse_step > c.max_units) fail("coarse_step must be 1..max_units");
  if (c.refined < 0) fail("refined must be at least 0");
  if (c.trials < 1) fail("trials must be at least 1");
  if (!(c.match_distance > 0)) fail("match_distance must be positive");
  if (!(c.accept_ratio > 0 && c.accept_ratio < 1)) fail("accept_ratio must be between 0 and 1");
  if (!(c.intact_distance > 0)) fail("intact_distance must be positive");
  if (c.stand_ticks < c.settle_ticks) fail("stand_ticks must be at least settle_ticks");
  if (c.tip_ticks < 1) fail("tip_ticks must be at least 1");
  if (c.refine_units < 0) fail("refine_units must be at least 0");
}

StancePredictor::StancePredictor(std::shared_ptr<const models::RobotModel> model, OffsetProbeConfig config)
    : model_(std::move(model)), config_(config) {
  validate(config_);
}

// The SimHal holding the stand pose on the hypothesis's body, as the probe holds it (no
// controller: ControlTick's stand pose), along `path`.
StandingSignature StancePredictor::simulate(const OffsetHypothesis& h, Path path) const {
  hal::SimHalOptions options;
  options.reset_after_fall_s = 0;  // a fallen prediction stays fallen: far from any stance
  auto sim = std::make_unique<hal::SimHal>(model_, options);
  if (h.units != 0) {
    models::Fault fault;
    fault.target = model_->joints.at(static_cast<std::size_t>(h.joint)).name;
    fault.kind = models::FaultKind::offset;
    fault.params = {static_cast<double>(h.units)};
    sim->inject(models::FaultSet({fault}));
  }
  hal::HardwareComponent hardware(std::move(sim));
  if (!hardware.configure() || !hardware.activate())
    throw std::runtime_error("offset probe: the simulated HAL did not start: " + hardware.last_error());
  LoopConfig loop;
  loop.rate_hz = model_->world.control_hz;
  ControlTick tick(loop, sim::start_pose(*model_));
  SignatureMeter meter;
  if (path == Path::tipping) {  // the first ticks after it is placed, as a stand-up places it
    for (int t = 0; t < config_.tip_ticks; ++t) tick.run(hardware, &meter);
    return meter.signature();
  }
  const auto stance = [&] {
    meter.reset();
    for (int t = 0; t < config_.settle_ticks; ++t) tick.run(hardware, nullptr);
    for (int t = 0; t < config_.measure_ticks; ++t) tick.run(hardware, &meter);
  };
  if (path == Path::corrected_from_start) hardware.set_correction(h.joint, h.units);
  stance();
  if (path == Path::corrected_after) {  // the probe's path: the stance, then the correction while standing
    hardware.set_correction(h.joint, h.units);
    stance();
  }
  return meter.signature();
}

const StandingSignature& StancePredictor::predicted(const OffsetHypothesis& h, Path path) {
  const auto key = std::make_tuple(static_cast<int>(path), h.joint, h.units);
  if (auto it = cache_.find(key); it != cache_.end()) return it->second;
  return cache_.emplace(key, simulate(h, path)).first->second;
}

const StandingSignature& StancePredictor::intact() { return predicted({0, 0}, Path::stance); }
const StandingSignature& StancePredictor::predict(const OffsetHypothesis& h) { return predicted(h, Path::stance); }
const StandingSignature& StancePredictor::predict_corrected(const OffsetHypothesis& h) {
  return predicted(h, Path::corrected_after);
}
const StandingSignature& StancePredictor::predict_placed(const OffsetHypothesis& h) {
  return predicted(h, Path::corrected_from_start);
}
const StandingSignature& StancePredictor::predict_tipping(const OffsetHypothesis& h) {
  return predicted(h, Path::tipping);
}

std::vector<OffsetHypothesis> StancePredictor::rank(const StandingSignature& measured, bool tipping) {
  const auto nearest_first = [&](std::vector<OffsetHypothesis>& hypotheses) {
    std::vector<std::pair<double, std::size_t>> order;
    for (std::size_t i = 0; i < hypotheses.size(); ++i)
      order.emplace_back(distance(tipping ? predict_tipping(hypotheses[i]) : predict(hypotheses[i]), measured), i);
    std::sort(order.begin(), order.end());
    std::vector<OffsetHypothesis> sorted;
    for (const auto& [d, i] : order) sorted.push_back(hypotheses[i]);
    hypotheses = std::move(sorted);
  };
  const int joints = static_cast<int>(model_->joints.size());
  std::vector<OffsetHypothesis> coarse;
  for (int j = 0; j < joints; ++j)
    for (int u = -config_.max_units; u <= config_.max_units; u += config_.coarse_step)
      if (u != 0) coarse.push_back({j, u});
  nearest_first(coarse);
  // every unit around the nearest coarse ones, and those again in one ranking
  std::vector<OffsetHypothesis> all;
  const auto add = [&](OffsetHypothesis h) {
    if (h.units == 0 || std::abs(h.units) > config_.max_units) return;
    for (const OffsetHypothesis& o : all)
      if (o.joint == h.joint && o.units == h.units) return;
    all.push_back(h);
  };
  const int refined = std::min(config_.refined, static_cast<int>(coarse.size()));
  for (int i = 0; i < refined; ++i)
    for (int du = 1 - config_.coarse_step; du < config_.coarse_step; ++du) add({coarse[i].joint, coarse[i].units + du});
  for (const OffsetHypothesis& h : coarse) add(h);
  nearest_first(all);
  return all;
}

std::string ProbeResult::summary(const models::RobotModel& model) const {
  std::string s;
  for (const ProbeTry& t : tried) {
    if (!s.empty()) s += ", ";
    s += model.joints.at(static_cast<std::size_t>(t.hypothesis.joint)).name + (t.hypothesis.units > 0 ? "+" : "") +
         std::to_string(t.hypothesis.units) + " (predicted " + log::fixed(t.predicted, 3) + ", change " +
         log::fixed(t.change, 3) + ", corrected " +
         log::fixed(t.corrected, 3) + ", from intact " + log::fixed(t.from_intact, 3) + (t.fell ? ", fell" : "") + ")";
  }
  return s;
}

models::FaultSet corrected_body(const models::FaultSet& body, const std::map<std::string, int>& corrections) {
  std::vector<models::Fault> faults = body.faults();
  for (const auto& [joint, units] : corrections) {
    if (units == 0) continue;
    auto it = std::find_if(faults.begin(), faults.end(), [&](const models::Fault& f) {
      return f.target == joint && f.kind == models::FaultKind::offset;
    });
    if (it == faults.end()) {
      models::Fault f;
      f.target = joint;
      f.kind = models::FaultKind::offset;
      f.params = {0.0};
      it = faults.insert(faults.end(), f);
    }
    it->params[0] -= units;
    if (it->params[0] == 0) faults.erase(it);
  }
  return models::FaultSet(std::move(faults));
}

std::string to_string(const std::map<std::string, int>& corrections) {
  std::string s;
  for (const auto& [joint, units] : corrections) {
    if (!s.empty()) s += " ";
    s += joint + ":" + (units > 0 ? "+" : "") + std::to_string(units);
  }
  return s;
}

ProbeResult probe_offsets(RobotTrials& trials, hal::HardwareComponent& hardware, StancePredictor& predictor,
                          const OffsetProbeConfig& config) {
  validate(config);
  ProbeResult result;
  const std::array<int, hal::kJointCount> base = hardware.corrections();
  const double start_s = trials.robot_seconds();
  // every correction tried is taken back on every way out, but the one kept
  struct Restore {
    hal::HardwareComponent& hardware;
    const std::array<int, hal::kJointCount>& base;
    ~Restore() {
      for (int j = 0; j < hal::kJointCount; ++j) hardware.set_correction(j, base[j]);
    }
  };
  SignatureMeter meter;
  // the stance of a robot that has just stood for settle_ticks (stand_within)
  const auto stance = [&](bool& fell) {
    meter.reset();
    fell = !trials.hold(config.measure_ticks, &meter);
    return meter.signature();
  };
  {
    const Restore restore{hardware, base};
    const StandingSignature& intact = predictor.intact();
    // How near a hypothesis's prediction is to the stance measured (or the tipping).
    const auto predicted = [&](const OffsetHypothesis& h, bool tipping) {
      return distance(tipping ? predictor.predict_tipping(h) : predictor.predict(h), result.measured);
    };
    // One correction on the robot: applied, the robot's stance with it measured against
    // the model's prediction of the same path, taken back.
    const auto attempt = [&](const OffsetHypothesis& h, bool tipping) {
      ProbeTry t;
      t.hypothesis = h;
      t.predicted = predicted(h, tipping);
      const StandingSignature& expected = tipping ? predictor.predict_placed(h) : predictor.predict_corrected(h);
      t.change = tipping ? 0.0 : distance(predictor.predict(h), expected);
      hardware.set_correction(h.joint, base[h.joint] + h.units);
      t.fell = trials.stand_within(config.stand_ticks) != RobotTrials::Standing::stands;
      if (!t.fell) {
        const StandingSignature now = stance(t.fell);
        t.corrected = distance(now, expected);
        t.from_intact = distance(now, intact);
      }
      hardware.set_correction(h.joint, base[h.joint]);
      result.tried.push_back(t);
      return t;
    };
    // How far a try is off its prediction: a share of the change predicted (standing), the
    // distance itself (tipping).
    const auto miss = [](const ProbeTry& t, bool tipping) {
      if (t.fell || (!tipping && !(t.change > 0))) return std::numeric_limits<double>::infinity();
      return tipping ? t.corrected : t.corrected / t.change;
    };
    // Each hypothesis its prediction places near what the robot shows (and explaining most
    // of that), nearest first, tried on the robot as a correction: kept if with it the robot
    // stands as the model predicts. Standing: the stance after the correction made while
    // standing, within accept_ratio of the change predicted; tipping (it cannot stand): the
    // stance after a stand-up with the correction, within match_distance. The stance
    // before a correction tells the units to a few (ankle_roll_r +20 ranked +22 first);
    // the corrected stance to the unit (+20 0.02 of its change off, +19 and +21 0.3): the
    // units next to the one kept are tried too, the nearest miss kept.
    const auto try_corrections = [&](bool tipping) {
      const std::vector<OffsetHypothesis> ranked = predictor.rank(result.measured, tipping);
      result.nearest.assign(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(std::min(
                                                                   ranked.size(), ProbeResult::kNearestKept)));
      const double tolerance = tipping ? config.match_distance : config.accept_ratio;
      for (int i = 0; i < config.trials && i < static_cast<int>(ranked.size()); ++i) {
        const OffsetHypothesis& h = ranked[static_cast<std::size_t>(i)];
        const double near = predicted(h, tipping);
        if (near > config.match_distance || near > 0.5 * result.distance_before) return;  // the rest are farther
        result.explains_no_offset = false;
        ProbeTry best = attempt(h, tipping);
        if (miss(best, tipping) > tolerance) continue;
        for (const int step : {-1, 1}) {
          for (int k = 1; k <= config.refine_units; ++k) {
            const OffsetHypothesis next{h.joint, h.units + step * k};
            if (next.units == 0 || std::abs(next.units) > config.max_units) break;
            const ProbeTry t = attempt(next, tipping);
            if (miss(t, tipping) >= miss(best, tipping)) break;
            best = t;
          }
          if (best.hypothesis.units != h.units) break;  // the better side found
        }
        result.found = best.hypothesis;
        return;
      }
    };
    RobotTrials::Standing standing = trials.stand_within(config.stand_ticks);
    bool fell = false;
    if (standing == RobotTrials::Standing::stands) {
      result.measured = stance(fell);
      if (fell) standing = RobotTrials::Standing::falls_again;  // stood a second, and tipped over
    }
    if (standing == RobotTrials::Standing::stands) {
      result.distance_before = distance(result.measured, intact);
      result.explains_no_offset = true;
      if (result.distance_before > config.intact_distance) try_corrections(false);
    } else if (standing == RobotTrials::Standing::falls_again) {
      // it cannot stand on this body: its signature is its first ticks after a stand-up
      result.cannot_stand = true;
      TipMeter tip(config.tip_ticks);
      for (int waited = 0; !tip.done() && waited < config.stand_ticks; waited += config.tip_ticks)
        trials.stand_within(config.tip_ticks, &tip);
      result.measured = tip.signature();
      result.distance_before = distance(result.measured, predictor.predict_tipping(OffsetHypothesis{0, 0}));
      try_corrections(true);
    }
  }
  if (result.found) hardware.set_correction(result.found->joint, base[result.found->joint] + result.found->units);
  result.robot_s = trials.robot_seconds() - start_s;
  return result;
}

}  // namespace regait::daemon
