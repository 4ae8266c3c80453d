#include "daemon/api_facade.hpp"

#include <cmath>
#include <numbers>

#include "evolution/genome.hpp"
#include "models/faults.hpp"
#include "sim/sim_version.hpp"
#include "storage/record_json.hpp"

namespace regait::daemon {

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using web::ApiError;
using storage::optional_json;

// A JSON text stored by the archive, as JSON again (null if absent or unreadable).
json stored_json(const std::optional<std::string>& text) {
  if (!text) return nullptr;
  try {
    return json::parse(*text);
  } catch (const json::exception&) {
    return *text;
  }
}

json optional_json(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }
json optional_json(const std::optional<pid_t>& v) { return v ? json(*v) : json(nullptr); }

// The archive's refusals as HTTP: unknown ids 404, ambiguous or malformed ones 400.
[[noreturn]] void rethrow_storage(const storage::StorageError& e) {
  using Kind = storage::StorageError::Kind;
  if (e.kind() == Kind::not_found) throw ApiError(404, "not_found", e.what());
  if (e.kind() == Kind::ambiguous || e.kind() == Kind::invalid_input) throw ApiError(400, "bad_request", e.what());
  throw ApiError(500, storage::to_string(e.kind()), e.what());
}

json outcome_json(const evolution::Outcome& o) {
  return storage::to_json(storage::EvaluationNumbers{o.fitness, o.distance_m, o.lateral_m, o.heading_deg, o.survived_ticks,
                                                 o.fell, o.steps, o.slip_m, o.energy_j, o.diverged});
}

json fault_event_json(const storage::FaultEvent& e) {
  return {{"id", e.id},
          {"target", e.joint_or_sensor},
          {"kind", e.kind},
          {"params", stored_json(e.params_json)},
          {"source", e.source},
          {"confidence", optional_json(e.confidence)},
          {"evidence", stored_json(e.evidence_json)},
          {"at", e.at},
          {"cleared_at", optional_json(e.cleared_at)},
          {"active", !e.cleared_at.has_value()}};
}

json fault_json(const models::Fault& f, const char* source) {
  return {{"target", f.target}, {"kind", std::string(models::fault_kind_name(f.kind))}, {"params", f.params},
          {"source", source}};
}

// The faults on the body now: those injected (the injector's set, if there is one), then
// those the supervisor's condition holds (diagnosed).
json active_faults_json(const hal::FaultInjector* injector, const std::string& condition) {
  json active = json::array();
  if (injector) {
    const models::FaultSet injected = injector->injected();
    for (const models::Fault& f : injected.faults()) active.push_back(fault_json(f, "injected"));
  }
  try {
    const models::FaultSet diagnosed = models::FaultSet::parse(condition);
    for (const models::Fault& f : diagnosed.faults()) active.push_back(fault_json(f, "detected"));
  } catch (const models::FaultError&) {
  }
  return active;
}

json deployment_json(const storage::Deployment& d) {
  return {{"id", d.id},
          {"genome", d.genome_hash},
          {"at", d.at},
          {"reason", d.reason},
          {"body_condition", optional_json(d.body_condition_id)},
          {"fitness_before", optional_json(d.fitness_before)},
          {"fitness_after", optional_json(d.fitness_after)}};
}

// The daemon's own estimate of the distance walked (docs/api.md, "odometry").
json odometry_json(const Odometry& odometry) {
  const OdometryStatus o = odometry.status();
  const auto last_10s = odometry.distance_over(10);
  return {{"forward_m", o.forward_m},
          {"lateral_m", o.lateral_m},
          {"heading_deg", o.heading_rad * 180 / std::numbers::pi},
          {"path_m", o.path_m},
          {"last_10s_m", last_10s ? json(*last_10s) : json(nullptr)},
          {"tracking", o.tracking},
          {"stance_foot", o.stance_foot},
          {"stance_changes", o.stance_changes},
          {"suspensions", o.suspensions},
          {"discontinuities", o.discontinuities}};
}

json error_bits_json(std::uint8_t bits) {
  json names = json::array();
  if (bits & hal::kJointOverheated) names.push_back("overheated");
  if (bits & hal::kJointOverload) names.push_back("overload");
  if (bits & hal::kJointInputVoltage) names.push_back("input_voltage");
  if (bits & hal::kJointElectricalShock) names.push_back("electrical_shock");
  if (bits & hal::kJointMotorEncoder) names.push_back("motor_encoder");
  if (bits & hal::kJointNoReply) names.push_back("no_reply");
  if (bits & hal::kJointTorqueOff) names.push_back("torque_off");
  return names;
}

// The servo bus (docs/hardware.md): per-tick bus time, lost replies, hardware errors, reboots.
json bus_json(const hal::BusStats& b, const models::RobotModel& model) {
  json servos = json::array();
  for (int j = 0; j < hal::kJointCount; ++j)
    servos.push_back({{"joint", model.joints[j].name}, {"id", b.ids[j]}, {"torque", b.torque[j]},
                      {"hardware_error", b.hardware_error[j]}, {"reboots", b.joint_reboots[j]},
                      {"voltage_v", b.voltage_v[j]}});
  return {{"port", b.port}, {"baud", b.baud}, {"ticks", b.ticks}, {"bus_time_p50_us", b.p50_us},
          {"bus_time_p99_us", b.p99_us}, {"bus_time_max_us", b.max_us}, {"retries", b.retries},
          {"missed_replies", b.missed_replies}, {"crc_errors", b.crc_errors}, {"bad_packets", b.bad_packets},
          {"reboots", b.reboots}, {"hardware_errors", b.hardware_errors}, {"watchdog_trips", b.watchdog_trips},
          {"servos", servos}};
}

models::FaultSet parse_condition(const std::string& text) {
  try {
    return models::FaultSet::parse(text);
  } catch (const models::FaultError& e) {
    throw ApiError(400, "bad_fault", e.what());
  }
}

}  // namespace

ApiFacade::ApiFacade(std::shared_ptr<const models::RobotModel> model, Supervisor& supervisor, ControlLoop& loop,
                     hal::FaultInjector* injector, storage::Archive& archive)
    : model_(std::move(model)),
      model_hash_(models::content_hash(*model_)),
      supervisor_(supervisor),
      loop_(loop),
      injector_(injector),
      archive_(archive) {
  model_json_ = json::parse(models::to_json(*model_, -1));
  model_json_["hash"] = model_hash_;
}

double ApiFacade::uptime_s() const { return std::chrono::duration<double>(Clock::now() - started_).count(); }

double ApiFacade::tick_rate_hz(std::uint64_t ticks) {
  std::lock_guard lock(rate_mutex_);
  const auto now = Clock::now();
  // Two samples at least a second apart: the rate of the second before the newer one.
  if (now - rate_at_ >= std::chrono::seconds(1)) {
    previous_rate_at_ = rate_at_, previous_rate_ticks_ = rate_ticks_;
    rate_at_ = now, rate_ticks_ = ticks;
  }
  const double seconds = std::chrono::duration<double>(now - previous_rate_at_).count();
  return seconds > 0 ? static_cast<double>(ticks - previous_rate_ticks_) / seconds : 0.0;
}

json ApiFacade::status() {
  const LoopStatus s = loop_.status();
  const SupervisorCounters c = supervisor_.counters();
  json genome = nullptr;
  if (!c.running_genome.empty())
    genome = {{"hash", c.running_genome}, {"fitness", c.running_fitness}, {"distance_m", c.running_distance_m},
              {"condition", c.condition}};
  json recovery = nullptr;
  if (c.recover_run)
    recovery = {{"run", *c.recover_run}, {"condition", c.condition}, {"child_pid", optional_json(c.child_pid)},
                {"child_starts", c.child_starts}, {"verified", c.verified}};
  json last_deployment = nullptr;
  try {
    const auto recent = archive_.deployments(1);
    if (!recent.empty()) last_deployment = deployment_json(recent.front());
  } catch (const storage::StorageError&) {
    // the status stays available while the archive is busy
  }
  const LoopConfig& config = loop_.config();
  json out = {{"state", to_string(s.mode)},
          {"uptime_s", uptime_s()},
          {"ticks", s.ticks},
          {"rate_hz", config.rate_hz},
          {"time_scale", config.time_scale},
          {"tick_rate_hz", tick_rate_hz(s.ticks)},
          {"target_tick_rate_hz", config.rate_hz * config.time_scale},
          {"deadline_misses", s.deadline_misses},
          {"falls", s.falls},
          {"max_tick_us", s.max_tick_us},
          {"realtime", s.realtime},
          {"hal", s.hal_state},
          {"genome", genome},
          {"condition", c.condition},
          {"active_faults", active_faults_json(injector_, c.condition)},
          {"recovery", recovery},
          {"deployments", c.deployments},
          {"repertoire", {{"conditions", c.repertoire_entries}, {"deployments", c.repertoire_deployments},
                          {"reverts", c.reverts}}},
          {"calibration", c.calibration},
          {"offset_probe", {{"probes", c.probes}, {"calibrations", c.calibrations}}},
          {"fall_trials", {{"sessions", c.fall_trial_sessions}, {"deployments", c.fall_trial_deployments}}},
          {"last_deployment", last_deployment},
          {"odometry", odometry_ ? odometry_json(*odometry_) : json(nullptr)}};
  if (bus_) out["bus"] = bus_json(bus_->bus_stats(), *model_);
  out["on_robot"] = nullptr;
  if (on_robot_) {
    const OnRobotStatus o = on_robot_->status();
    out["on_robot"] = {{"state", o.state}, {"sessions", o.sessions}, {"trials", o.trials},
                       {"baseline_m", optional_json(o.baseline_m)}, {"best_m", optional_json(o.best_m)},
                       {"best_genome", o.best_genome.empty() ? json(nullptr) : json(o.best_genome)},
                       {"deployed", o.deployed}, {"last_error", o.last_error}};
  }
  return out;
}

json ApiFacade::frame() {
  const std::optional<hal::Frame> f = loop_.latest_frame();
  if (!f) throw ApiError(503, "no_frame", "no frame read yet");
  const hal::Command command = loop_.last_command();
  json joints = json::array();
  for (int j = 0; j < hal::kJointCount; ++j) {
    const hal::JointReading& r = f->joints[j];
    joints.push_back({{"name", model_->joints[j].name}, {"position_units", r.position_units}, {"load", r.load},
                      {"temperature_c", r.temperature_c}, {"errors", error_bits_json(r.errors)},
                      {"target_units", command.targets[j]}});
  }
  json imu = nullptr;
  if (f->imu.present)
    imu = {{"orientation_rad", f->imu.orientation}, {"rate_rad_s", f->imu.rate}, {"accel_m_s2", f->imu.accel}};
  json feet = json::array();
  for (int i = 0; i < f->foot_count; ++i) feet.push_back(f->foot_contact[i]);
  json psd = nullptr;
  if (f->psd_present) psd = {{"in_range", f->psd_in_range}, {"distance_m", f->psd_distance_m}};
  json camera = nullptr;
  if (f->camera_present)
    camera = {{"target_visible", f->target_visible}, {"bearing_h_rad", f->target_bearing_h_rad},
              {"bearing_v_rad", f->target_bearing_v_rad}, {"size_rad", f->target_size_rad}};
  return {{"sequence", f->sequence}, {"timestamp_s", static_cast<double>(f->timestamp_ns) * 1e-9},
          {"torque_enabled", command.torque_enabled}, {"joints", joints}, {"imu", imu},
          {"foot_contact", feet}, {"psd", psd}, {"camera", camera}};
}

json ApiFacade::controller() {
  const auto deployed = loop_.deployed();
  if (!deployed) return {{"genome", nullptr}, {"note", "no controller deployed: the loop holds the fallback"}};
  const SupervisorCounters c = supervisor_.counters();
  json out = {{"genome", deployed->hash},
              {"text", evolution::to_text(deployed->genome)},
              {"length", deployed->genome.size()},
              {"listing", evolution::to_listing(deployed->genome)},
              {"condition", c.condition},
              {"fitness", nullptr},
              {"distance_m", nullptr},
              {"deployment", nullptr}};
  if (c.running_genome == deployed->hash) out["fitness"] = c.running_fitness, out["distance_m"] = c.running_distance_m;
  try {
    for (const auto& d : archive_.deployments(10))
      if (d.genome_hash == deployed->hash) {
        out["deployment"] = deployment_json(d);
        break;
      }
  } catch (const storage::StorageError&) {
  }
  return out;
}

json ApiFacade::deploy(const std::string& genome_id) {
  evolution::Genome genome;
  std::string hash;
  try {
    const storage::StoredGenome stored = archive_.genome(genome_id);
    hash = stored.hash;
    if (stored.kind != storage::GenomeKind::lgp) {
      throw ApiError(400, "bad_request", "genome " + stored.hash.substr(0, 12) + " is a " + to_string(stored.kind) +
                                             " table, not a controller program: the daemon deploys programs");
    }
    genome = evolution::parse_genome(stored.text);
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
  Supervisor::ManualDeployment done;
  try {
    done = supervisor_.deploy_by_hand(genome, std::chrono::seconds(60));
  } catch (const std::future_error&) {
    throw ApiError(503, "unavailable", "the supervisor stopped before deploying");
  } catch (const std::runtime_error& e) {
    throw ApiError(503, "unavailable", e.what());
  }
  return {{"genome", done.genome_hash}, {"condition", done.condition}, {"reason", "by hand (api)"},
          {"outcome", outcome_json(done.outcome)}};
}

json ApiFacade::faults(int limit) {
  json events = json::array();
  try {
    for (const auto& e : archive_.fault_events(false, limit)) events.push_back(fault_event_json(e));
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
  return {{"faults", events},
          {"condition", supervisor_.counters().condition},
          {"injected", injector_ ? injector_->injected().to_string() : ""}};
}

json ApiFacade::inject(const std::string& target, const std::string& kind, const std::vector<double>& params) {
  if (!injector_) throw ApiError(409, "no_sim", "fault injection needs a backend that takes faults (the sim backend)");
  const auto fault_kind = models::fault_kind_from_name(kind);
  if (!fault_kind)
    throw ApiError(400, "bad_fault",
                   "kind '" + kind + "': expected locked, limp, weak, offset, drift, sensor_dead or sensor_noise");
  models::FaultSet faults;
  try {
    faults = models::FaultSet({models::Fault{target, *fault_kind, params}});
    models::validate_faults(*model_, faults);
  } catch (const models::FaultError& e) {
    throw ApiError(400, "bad_fault", e.what());
  }
  std::vector<std::int64_t> ids;
  try {
    ids = supervisor_.inject(faults);
  } catch (const models::FaultError& e) {
    // valid alone, but not with what is injected already (the same kind twice, locked and limp)
    throw ApiError(409, "conflicting_fault", e.what());
  }
  return {{"id", ids.empty() ? json(nullptr) : json(ids.front())},
          {"fault", faults.to_string()},
          {"injected", injector_->injected().to_string()}};
}

json ApiFacade::clear_fault(std::int64_t event_id) {
  if (supervisor_.clear_injected_event(event_id))
    return {{"id", event_id}, {"cleared", true}, {"injected", injector_ ? injector_->injected().to_string() : ""}};
  std::vector<storage::FaultEvent> events;
  try {
    events = archive_.fault_events(false, 10000);
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
  for (const auto& e : events) {
    if (e.id != event_id) continue;
    if (e.cleared_at) throw ApiError(409, "already_cleared", "fault event " + std::to_string(event_id) + " was cleared at " + *e.cleared_at);
    if (e.source != "injected")
      throw ApiError(409, "not_injected", "fault event " + std::to_string(event_id) +
                                              " was diagnosed, not injected: it clears when the joint follows its commands again");
    throw ApiError(409, "not_active", "fault event " + std::to_string(event_id) + " was injected into an earlier daemon run");
  }
  throw ApiError(404, "not_found", "no fault event " + std::to_string(event_id));
}

json ApiFacade::genomes(const std::string& faults, int limit) {
  const std::string condition = parse_condition(faults).to_string();
  json list = json::array();
  json condition_id = nullptr;
  try {
    if (const auto found = archive_.find_body_condition(model_hash_, condition)) {
      condition_id = found->id;
      for (const auto& r : archive_.best({found->id, storage::RankBy::fitness, limit, std::string(sim::sim_version())})) {
        json g = storage::to_json(r.genome);
        g["evaluation"] = storage::to_json(r.evaluation);
        list.push_back(std::move(g));
      }
    }
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
  return {{"faults", condition}, {"body_condition", condition_id}, {"genomes", list}};
}

json ApiFacade::genome(const std::string& genome_id) {
  try {
    const storage::GenomeDetail d = archive_.genome_detail(genome_id, 100);
    json genome = storage::to_json(d.genome);
    genome["listing"] = evolution::to_listing(evolution::parse_genome(d.genome.text));
    json evaluations = json::array();
    for (const auto& e : d.evaluations) evaluations.push_back(storage::to_json(e));
    return {{"genome", genome}, {"evaluations", evaluations}, {"lineage", storage::to_json(d.lineage)}};
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
}

namespace {

json run_json(const storage::Run& r, const storage::Archive& archive) {
  std::optional<storage::BodyCondition> body;
  if (r.body_condition_id) {
    try {
      body = archive.body_condition(*r.body_condition_id);
    } catch (const storage::StorageError&) {
    }
  }
  json j = storage::to_json(r, body);
  j["pid"] = optional_json(r.pid);
  return j;
}

}  // namespace

json ApiFacade::runs(int limit) {
  try {
    json list = json::array();
    for (const auto& r : archive_.runs(limit)) list.push_back(run_json(r, archive_));
    return {{"runs", list}};
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
}

json ApiFacade::run_stats(std::int64_t run_id) {
  try {
    if (!archive_.has_run(run_id)) throw ApiError(404, "not_found", "no run " + std::to_string(run_id));
    json rows = json::array();
    for (const auto& s : archive_.run_stats(run_id))
      rows.push_back({{"tournament", s.tournament}, {"best_fitness", s.best_fitness},
                      {"tournament_best_fitness", s.tournament_best_fitness}, {"mean_length", s.mean_length},
                      {"best_distance_m", s.best_distance_m}, {"evaluations", s.evaluations}});
    return {{"run", run_json(archive_.run(run_id), archive_)}, {"stats", rows}};
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
}

web::MetricsSnapshot ApiFacade::metrics() {
  const LoopStatus s = loop_.status();
  const SupervisorCounters c = supervisor_.counters();
  web::MetricsSnapshot m;
  m.uptime_s = uptime_s();
  m.ticks = s.ticks;
  m.deadline_misses = s.deadline_misses;
  m.hal_errors = s.hal_errors;
  m.hal_recoveries = s.recoveries;
  m.fallback_ticks = s.fallback_ticks;
  m.falls = s.falls;
  m.controller_swaps = s.swaps;
  m.tick_bucket_bounds_us.assign(kTickBucketsUs.begin(), kTickBucketsUs.end());
  m.tick_bucket_counts.assign(s.tick_histogram.begin(), s.tick_histogram.end());
  m.tick_sum_us = s.tick_sum_us;
  m.max_tick_us = s.max_tick_us;
  m.realtime = s.realtime;
  if (const auto f = loop_.latest_frame())
    for (int j = 0; j < hal::kJointCount; ++j) m.servo_temperatures_c.emplace_back(model_->joints[j].name, f->joints[j].temperature_c);
  m.faults_injected = static_cast<std::uint64_t>(c.injections);
  m.faults_diagnosed = static_cast<std::uint64_t>(c.diagnoses);
  m.faults_cleared = static_cast<std::uint64_t>(c.clearings);
  m.faults_active_injected = injector_ ? injector_->injected().size() : 0;
  try {
    m.faults_active_detected = models::FaultSet::parse(c.condition).size();
  } catch (const models::FaultError&) {
  }
  m.recoveries = static_cast<std::uint64_t>(c.recoveries);
  m.recovery_running = c.recover_run.has_value();
  m.recovery_child_starts = static_cast<std::uint64_t>(c.child_starts);
  m.recovery_child_failures = static_cast<std::uint64_t>(c.child_failures);
  m.improvements_verified = static_cast<std::uint64_t>(c.verified);
  m.deployments = static_cast<std::uint64_t>(c.deployments);
  m.manual_deployments = static_cast<std::uint64_t>(c.manual_deployments);
  m.offset_probes = static_cast<std::uint64_t>(c.probes);
  m.calibrations = static_cast<std::uint64_t>(c.calibrations);
  m.calibration_units.assign(c.calibration.begin(), c.calibration.end());
  if (bus_) {
    const hal::BusStats b = bus_->bus_stats();
    m.bus = true;
    m.bus_bucket_bounds_us = b.bucket_bounds_us;
    m.bus_bucket_counts = b.bucket_counts;
    m.bus_sum_us = b.sum_us;
    m.bus_p50_us = b.p50_us;
    m.bus_p99_us = b.p99_us;
    m.bus_max_us = b.max_us;
    m.bus_retries = b.retries;
    m.bus_missed_replies = b.missed_replies;
    m.bus_crc_errors = b.crc_errors;
    m.bus_reboots = b.reboots;
  }
  if (odometry_) {
    const OdometryStatus o = odometry_->status();
    m.odometry = true;
    m.odometry_forward_m = o.forward_m;
    m.odometry_path_m = o.path_m;
    m.odometry_heading_rad = o.heading_rad;
  }
  return m;
}

}  // namespace regait::daemon

namespace regait::daemon {

json ApiFacade::model() { return model_json_; }

json ApiFacade::deployments(int limit) {
  try {
    json list = json::array();
    for (const storage::Deployment& d : archive_.deployments(limit)) {
      json entry = deployment_json(d);
      entry["faults"] = nullptr;
      entry["outcome"] = nullptr;
      if (d.body_condition_id) {
        // the genome's simulated outcome on the body it was deployed for (this simulator first)
        const std::vector<storage::StoredEvaluation> evaluations = archive_.evaluations(d.genome_hash);
        const storage::StoredEvaluation* best = nullptr;
        for (const auto& e : evaluations) {
          if (e.body_condition.id != *d.body_condition_id) continue;
          if (!best || e.sim_version == sim::sim_version()) best = &e;
        }
        if (best) {
          entry["faults"] = best->body_condition.faults;
          entry["outcome"] = storage::to_json(best->numbers);
        } else {
          entry["faults"] = archive_.body_condition(*d.body_condition_id).faults;
        }
      }
      list.push_back(std::move(entry));
    }
    return {{"deployments", list}};
  } catch (const storage::StorageError& e) {
    rethrow_storage(e);
  }
}

namespace {

// Numbers for the stream: a tenth of a unit, a hundredth of a degree or of the load is
// what a picture can show, and the frames stay small.
double rounded(double v, double step) { return std::isfinite(v) ? std::round(v / step) * step : 0.0; }

// The walked-distance history's spacing: the page's live plot samples as often (plots.js).
constexpr double kHistoryEveryS = 0.25;

}  // namespace

// Each sample's wall time (as the push channel's "t") from the robot time between it and
// the newest frame at the loop's time scale; none when the loop runs as fast as it can.
json ApiFacade::odometry_history(int seconds) {
  if (!odometry_) throw web::ApiError(404, "not_found", "this daemon estimates no walked distance");
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const OdometryStatus o = odometry_->status();
  const double scale = loop_.config().time_scale;
  json samples = json::array();
  for (const OdometrySample& s : odometry_->history(seconds, kHistoryEveryS))
    samples.push_back({scale > 0 ? json(now - (o.time_s - s.time_s) / scale) : json(nullptr), s.time_s,
                       rounded(s.forward_m, 1e-4)});
  return {{"t", now},
          {"robot_s", o.time_s},
          {"time_scale", scale},
          {"every_s", std::max(kHistoryEveryS, odometry_->config().sample_period_s)},
          {"columns", {"t", "robot_s", "forward_m"}},
          {"samples", std::move(samples)}};
}

json ApiFacade::live() {
  // What /api/status and /api/frame read (the loop's snapshots, the supervisor's
  // counters, the injector's set), never the archive: this runs api.stream_rate_hz times
  // a second.
  const LoopStatus s = loop_.status();
  const SupervisorCounters c = supervisor_.counters();
  const std::optional<hal::Frame> f = loop_.latest_frame();
  json out = {{"t", std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count()},
              {"state", to_string(s.mode)},
              {"ticks", s.ticks},
              {"falls", s.falls},
              {"genome", c.running_genome},
              {"fitness", c.running_fitness},
              {"distance_m", c.running_distance_m},
              {"condition", c.condition},
              {"recovery", c.recover_run ? json(*c.recover_run) : json(nullptr)},
              // changes whenever the timeline does: the page fetches it again then
              {"events", c.diagnoses + c.clearings + c.deployments + c.recoveries + c.injections + c.reverts}};
  out["faults"] = active_faults_json(injector_, c.condition);
  if (f) {
    json units = json::array(), load = json::array(), temperature = json::array(), errors = json::array();
    for (int j = 0; j < hal::kJointCount; ++j) {
      const hal::JointReading& r = f->joints[j];
      units.push_back(rounded(r.position_units, 0.1));
      load.push_back(rounded(r.load, 0.001));
      temperature.push_back(rounded(r.temperature_c, 0.01));
      errors.push_back(r.errors);
    }
    out["robot_s"] = static_cast<double>(f->timestamp_ns) * 1e-9;
    out["sequence"] = f->sequence;
    out["units"] = std::move(units);
    out["load"] = std::move(load);
    out["temperature_c"] = std::move(temperature);
    out["errors"] = std::move(errors);
    out["imu_rad"] = f->imu.present ? json(f->imu.orientation) : json(nullptr);
    json feet = json::array();
    for (int i = 0; i < f->foot_count; ++i) feet.push_back(f->foot_contact[i]);
    out["feet"] = std::move(feet);
  }
  if (odometry_) {
    const OdometryStatus o = odometry_->status();
    out["odometry"] = {{"tracking", o.tracking}, {"forward_m", o.forward_m}, {"lateral_m", o.lateral_m},
                       {"heading_rad", o.heading_rad}, {"path_m", o.path_m}};
  } else {
    out["odometry"] = nullptr;
  }
  return out;
}

}  // namespace regait::daemon
