#include "daemon/supervisor.hpp"

#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <utility>

#include "base/log.hpp"
#include "daemon/tilt_profile.hpp"
#include "evolution/mirror_image.hpp"
#include "models/faults.hpp"
#include "sim/run_config.hpp"
#include "sim/sim_state.hpp"
#include "sim/sim_version.hpp"

namespace regait::daemon {

namespace {
// A gait judged for offsets and drifts walks at least this far in an evaluation on the
// body as diagnosed, without falling.
constexpr double kTiltGaitMinDistanceM = 0.2;
// s of robot time after a record begins in which a fall is the previous gait's.
constexpr double kRecordSettleS = 3.0;
// A fall the detector's report of a thermal shutdown follows within this long is the heat's
// (the report comes through its window; a robot on the limp leg falls after it).
constexpr double kHeatFallGraceS = 0.5;
// Frames an offset diagnosis is judged over, at most (the detector's tilt window and its
// confirmations): one made this soon after a stance with no offset in it is not believed.
constexpr std::uint64_t kOffsetWindowTicks = 625;
}  // namespace

namespace {

using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

std::string short_hash(const std::string& h) { return h.substr(0, 12); }

// How long a child has after SIGTERM before SIGKILL. At shutdown it finishes its batch of
// tournaments (a nice-19 process on busy cores: seconds; 2 s was seen to be too short)
// and writes its summary and archive rows, within the unit's TimeoutStopSec of 15 s. When
// the body condition changes its work is obsolete, and the supervisor thread should not
// wait long for it.
constexpr int kChildStopGraceMs = 8000;
constexpr int kChildReplaceGraceMs = 2000;

// this file's fields: distances to the mm unless said
std::string fixed(double v, int digits = 3) { return log::fixed(v, digits); }

}  // namespace

Supervisor::Supervisor(std::shared_ptr<const models::RobotModel> model, storage::Archive& archive, ControlLoop& loop,
                       Detector& detector, hal::FaultInjector* injector, sim::EvaluationConfig evaluation,
                       RecoveryConfig config)
    : model_(std::move(model)),
      model_hash_(models::content_hash(*model_)),
      archive_(archive),
      loop_(loop),
      detector_(detector),
      injector_(injector),
      evaluation_(evaluation),
      config_(std::move(config)),
      fault_log_(archive_),
      falls_(static_cast<std::uint64_t>(std::lround(kHeatFallGraceS * loop_.config().rate_hz))),
      repertoire_(evaluation_, sim::joint_layout(*model_), RepertoireConfig{config_.repertoire_max_param_distance}) {
  std::filesystem::create_directories(config_.work_dir);
}

Supervisor::~Supervisor() { stop(); }

std::int64_t Supervisor::condition_id(const models::FaultSet& faults) {
  return archive_.ensure_body_condition(model_hash_, model_->name, faults.to_string());
}

evolution::Outcome Supervisor::evaluate(const evolution::Genome& genome, const models::FaultSet& faults,
                                        sim::TickObserver* observer) {
  const std::string key = evolution::content_hash(genome) + "|" + faults.to_string();
  if (observer == nullptr) {
    std::lock_guard lock(mutex_);
    if (const auto cached = outcomes_.find(key)) return *cached;
  }
  const auto damaged = std::make_shared<const models::RobotModel>(models::apply(*model_, faults));
  auto controller = sim::make_vrm_controller(genome, evaluation_, *model_);
  const evolution::Outcome outcome = sim::run_evaluation(damaged, controller, evaluation_, observer).outcome;
  std::lock_guard lock(mutex_);
  outcomes_.put(key, outcome);
  return outcome;
}

void Supervisor::archive_evaluation(const evolution::Genome& genome, const models::FaultSet& faults,
                                    const evolution::Outcome& outcome) {
  try {
    storage::GenomeRecord record;
    record.hash = evolution::content_hash(genome);
    record.text = evolution::to_text(genome);
    record.length = static_cast<int>(genome.size());
    archive_.put_genome(record);
    archive_.put_evaluation({record.hash, condition_id(faults), sim::sim_version(), to_numbers(outcome)});
    repertoire_.add(faults.to_string(), genome, outcome);
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
}

// The archive's best genomes for the 3 conditions nearest `faults`, then the mirror images
// of the best for the 3 nearest its mirror image (a walker learnt for the other side:
// docs/repertoire.md, "Mirror images"); each genome once.
std::vector<evolution::Genome> Supervisor::archived_candidates(const models::FaultSet& faults, int limit) {
  std::vector<evolution::Genome> out;
  std::set<std::string> hashes;
  const auto add = [&](const evolution::Genome& g) {
    if (hashes.insert(evolution::content_hash(g)).second) out.push_back(g);
  };
  // The intact body takes the genomes archived for it alone. A damaged body near it (a
  // weak joint) may hold a specialist that walks farther intact, but the repertoire's
  // answers are built around the walker it was built for (its lock angles, its gait's
  // loads): running the specialist leaves the faults it meets without an answer
  // (docs/decisions.md, "The intact body's genome").
  const bool exact_only = faults.empty();
  const auto best_near = [&](const models::FaultSet& condition, const auto& take) {
    for (const storage::NearCondition& near : archive_.nearest_body_conditions(model_hash_, condition.to_string(), 3)) {
      if (exact_only && !near.exact) continue;
      for (const storage::RankedGenome& r : archive_.best({near.condition.id, storage::RankBy::fitness, limit, std::string(sim::sim_version())})) {
        try {
          take(evolution::parse_genome(r.genome.text));
        } catch (const std::exception&) {
        }
      }
    }
  };
  try {
    best_near(faults, add);
    std::optional<models::FaultSet> mirrored;
    try {
      mirrored = models::mirror_faults(*model_, faults);
    } catch (const models::FaultError&) {  // a part without its twin on this robot: no image
    }
    if (mirrored && *mirrored != faults) {
      const evolution::JointLayout layout = sim::joint_layout(*model_);
      best_near(*mirrored, [&](const evolution::Genome& g) {
        if (const auto image = evolution::mirror_image(g, layout)) add(*image);
      });
    }
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
  return out;
}

// What a gait does to the detector's tilt residual (a gait on its foot edges is not an
// offset): simulated on the body as diagnosed, its offsets and drifts left out (they are
// what the residual is to show), so that a controller evolved for a locked knee is judged
// by how it stands on that knee. Deterministic: once per genome and body.
TiltProfile Supervisor::tilt_profile(const DeployedController& controller) {
  models::FaultSet body;
  for (const models::Fault& f : condition_.faults())
    if (f.kind != models::FaultKind::offset && f.kind != models::FaultKind::drift)
      body = body.with(models::FaultSet({f}));
  const std::string key = controller.hash + "|" + body.to_string();
  std::optional<TiltProfile> cached = tilt_profiles_.find(key);
  if (!cached) {
    auto model = body.empty() ? model_ : std::make_shared<const models::RobotModel>(models::apply(*model_, body));
    cached = simulate_tilt_profile(model, controller, detector_.config());
    tilt_profiles_.put(key, *cached);
    const TiltProfile& t = *cached;
    log::debug("detector.tilt_profile", {{"genome", short_hash(controller.hash)}, {"body", body.to_string()},
                                        {"roll_foot0_rad", fixed(t.roll[0], 4)}, {"roll_foot1_rad", fixed(t.roll[1], 4)},
                                        {"pitch_foot0_rad", fixed(t.pitch[0], 4)}, {"pitch_foot1_rad", fixed(t.pitch[1], 4)}});
  }
  return *cached;
}

// Offsets and drifts are told from the tilt of a stance on a flat foot: judged only with
// a gait that walks on the body as diagnosed (recovery standers that fall or shuffle gave
// ankle offsets that came and went, each restarting the recovery).
void Supervisor::judge_tilt_for(const std::string& hash, const evolution::Outcome& outcome) {
  const bool walks = !outcome.fell && outcome.distance_m >= kTiltGaitMinDistanceM;
  detector_.judge_tilt(walks);
  if (!walks)
    log::info("detector.tilt_suspended", {{"genome", short_hash(hash)}, {"distance_m", fixed(outcome.distance_m, 3)},
                                          {"fell", outcome.fell ? "true" : "false"}});
}

// A record begins with the robot upright: a genome swapped in while the robot lies on the
// floor starts from the stand pose once it is up, and what the odometry saw meanwhile is
// the fall's, not the gait's. update_record() takes it then.
void Supervisor::begin_record() {
  record_waits_for_running_ = false;
  fall_excused_ = false;
  start_record();
}

void Supervisor::start_record() {
  const LoopStatus s = loop_.status();
  record_waits_for_running_ = s.mode == LoopMode::fallen;
  if (record_waits_for_running_) return;
  record_ticks_ = s.ticks;
  record_falls_ = s.falls;
  record_forward_m_ = odometry_ ? odometry_->forward_m() : 0.0;
  if (odometry_) record_mark_ = odometry_->mark();
}

// A fall in the first seconds of a record is the state the robot was in when it began
// (a walker already tipping over on the new fault when its successor was swapped in),
// not the new gait's: the record starts again once the robot is up.
void Supervisor::update_record() {
  const LoopStatus s = loop_.status();
  falls_.observe(s.falls, s.ticks, detector_.overheated_joints() != 0);
  if (falls_.heat_falls() > heat_falls_logged_) {
    heat_falls_logged_ = falls_.heat_falls();
    log::info("fall.thermal", {{"falls", std::to_string(s.falls)},
                               {"note", "a servo in thermal shutdown: not counted against the gait"}});
  }
  if (record_waits_for_running_) {
    if (s.mode == LoopMode::running) start_record();
    return;
  }
  const double since_s = static_cast<double>(s.ticks - std::min(s.ticks, record_ticks_)) / loop_.config().rate_hz;
  if (!fall_excused_ && s.falls > record_falls_ && since_s < kRecordSettleS) {
    fall_excused_ = true;  // once per record: a gait that falls again at once has fallen
    record_waits_for_running_ = true;
  }
}

RobotRecord Supervisor::running_record() const {
  RobotRecord r;
  if (record_waits_for_running_) return r;  // nothing yet: the prediction stands
  const LoopStatus s = loop_.status();
  r.robot_s = static_cast<double>(s.ticks - std::min(s.ticks, record_ticks_)) / loop_.config().rate_hz;
  r.falls = falls_.gait_falls_since(record_ticks_);  // not the heat's (fall_ledger.hpp)
  // along the heading the robot had when the record started, as the prediction walks along
  // its start pose's; along the first heading if the odometry was reset since
  if (odometry_) {
    const auto p = odometry_->progress_since(record_mark_);
    r.measured_m = p ? p->forward_m : odometry_->forward_m() - record_forward_m_;
  }
  return r;
}

void Supervisor::deploy(const evolution::Genome& genome, const evolution::Outcome& outcome, const std::string& reason) {
  deploy(std::make_shared<const DeployedController>(genome, evaluation_, sim::joint_layout(*model_)), outcome, reason);
}

void Supervisor::deploy(std::shared_ptr<const DeployedController> controller, const evolution::Outcome& outcome,
                        const std::string& reason) {
  const double before = running_ ? running_outcome_.fitness : 0.0;
  const bool had = running_.has_value();
  const std::string hash = controller->hash;
  // The swap first: the robot gets the answer at once. Offsets and drifts are not judged
  // until the new gait's own tilt residual has been simulated, right after.
  detector_.judge_tilt(false);
  detector_.gait_changed();
  const std::uint64_t swaps = loop_.swaps();
  loop_.deploy(controller);
  // The frame it first runs on, for the log: the loop takes it up at its next tick (waited
  // for two ticks' worth of wall time at most; a loop not ticking shows "-").
  const LoopConfig& lc = loop_.config();
  const auto tick = std::chrono::duration<double>(lc.time_scale > 0 ? 1.0 / (lc.rate_hz * lc.time_scale) : 0.001);
  const auto until = Clock::now() + std::min(std::chrono::duration<double>(0.2), 2 * tick);
  while (loop_.swaps() == swaps && Clock::now() < until) std::this_thread::sleep_for(std::chrono::microseconds(200));
  const std::uint64_t first_frame = loop_.swaps() != swaps ? loop_.swap_frame() : 0;  // 0: not yet
  if (running_ && !condition_.empty()) {
    const RobotRecord walked = running_record();
    if (walked.robot_s >= policy().trial_s) robot_records_[evolution::content_hash(*running_)] = walked;
  }
  begin_record();
  deployed_falls_ = falls_.gait_falls();
  running_ = controller->genome;
  running_outcome_ = outcome;
  log::info("deployment", {{"genome", short_hash(hash)}, {"condition", condition_.to_string()},
                           {"fitness", fixed(outcome.fitness)}, {"distance_m", fixed(outcome.distance_m)},
                           {"before", had ? fixed(before) : "-"}, {"reason", reason},
                           {"first_frame", first_frame > 0 ? std::to_string(first_frame) : "-"}});
  detector_.expect_tilt(tilt_profile(*controller));
  judge_tilt_for(hash, outcome);
  archive_evaluation(controller->genome, condition_, outcome);
  try {
    storage::NewDeployment d;
    d.genome_hash = hash;
    d.reason = reason;
    d.body_condition_id = condition_id(condition_);
    if (had) d.fitness_before = before;
    d.fitness_after = outcome.fitness;
    archive_.record_deployment(d);
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
  {
    // after its deployments row: the status's genome and its last deployment agree
    std::lock_guard lock(mutex_);
    ++counters_.deployments;
    counters_.running_genome = hash;
    counters_.running_fitness = outcome.fitness;
    counters_.running_distance_m = outcome.distance_m;
  }
  if (condition_.empty()) remember_running();
}

// What the genome now running on the intact body is known to do on every condition the
// archive has evaluated it on (a repertoire build evaluates the shipped walker on each):
// on a diagnosis, the repertoire's genome is weighed against it without simulating.
void Supervisor::remember_running() {
  if (!running_) return;
  try {
    repertoire_.remember(archive_, evolution::content_hash(*running_), std::string(sim::sim_version()));
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
}

// On a new body condition, before anything is simulated, compiled or written: the
// repertoire's genome for the nearest condition, if it serves that condition better than
// the running genome is known to there (RecoveryPolicy, instant; on a refinement, as the
// robot has shown it on this body: as_observed), or, where the running genome's outcome
// there is not known, if it walks. It goes on trial on the robot like
// any recovery swap; the refinement that follows weighs both on the body as diagnosed.
void Supervisor::deploy_from_repertoire(const models::FaultSet& condition) {
  if (!config_.repertoire || condition.empty()) return;
  const std::optional<RepertoireMatch> match = repertoire_.nearest(condition);
  if (!match) {
    log::info("recovery.repertoire_miss", {{"condition", condition.to_string()},
                                          {"entries", std::to_string(repertoire_.size())}});
    return;
  }
  const RepertoireEntry& entry = *match->entry;
  const RecoveryPolicyConfig policy = this->policy();
  std::optional<evolution::Outcome> running_there;
  if (running_) {
    const std::string running_hash = evolution::content_hash(*running_);
    if (running_hash == entry.controller->hash) return;
    running_there = repertoire_.known(running_hash, entry.condition);
    // on a refinement of the diagnosis the robot's record of it on this body counts (on a
    // first diagnosis the record has only begun: the prediction decides)
    if (running_there) running_there = as_observed(*running_there, running_record(), policy);
  }
  const evolution::Outcome candidate = as_walked(entry.controller->hash, entry.outcome);
  const bool better = running_there ? should_deploy(candidate, *running_there, true, policy)
                                    : !candidate.fell && candidate.distance_m >= policy.walking_m;
  log::info("recovery.repertoire", {{"condition", condition.to_string()}, {"nearest", entry.condition},
                                    {"param_distance", fixed(match->similarity.param_distance, 3)},
                                    {"genome", short_hash(entry.controller->hash)},
                                    {"distance_m", fixed(entry.outcome.distance_m)},
                                    {"fell", entry.outcome.fell ? "true" : "false"},
                                    {"running_distance_m", running_there ? fixed(running_there->distance_m) : "-"},
                                    {"running_fell", running_there ? (running_there->fell ? "true" : "false") : "-"},
                                    {"decision", better ? "deploy" : "keep the running genome"}});
  if (!better) return;
  std::optional<Trial> trial;
  if (running_)
    trial = Trial{*running_, running_there.value_or(running_outcome_), running_record(), entry.controller->hash,
                  entry.outcome.distance_m};
  deploy(entry.controller, entry.outcome,
         "fault " + condition.to_string() + ": repertoire genome for " + entry.condition);
  trial_ = std::move(trial);
  std::lock_guard lock(mutex_);
  ++counters_.repertoire_deployments;
}

evolution::Outcome Supervisor::as_walked(const std::string& genome_hash, const evolution::Outcome& predicted) const {
  const auto it = robot_records_.find(genome_hash);
  return it == robot_records_.end() ? predicted : as_observed(predicted, it->second, policy());
}

void Supervisor::deploy_intact(const std::optional<evolution::Genome>& fallback_genome) {
  condition_ = {};
  std::vector<evolution::Genome> candidates = archived_candidates({}, 5);
  if (fallback_genome) candidates.push_back(*fallback_genome);
  std::optional<evolution::Genome> best;
  evolution::Outcome best_outcome;
  for (const auto& g : candidates) {
    const auto o = evaluate(g, {});
    archive_evaluation(g, {}, o);  // the starting genome is imported into the archive here
    if (!best || o.fitness > best_outcome.fitness) best = g, best_outcome = o;
  }
  if (!best) {
    log::warn("supervisor.no_genome", {{"note", "no genome for the intact body: the loop holds the fallback"}});
    return;
  }
  if (running_ && evolution::content_hash(*running_) == evolution::content_hash(*best)) {
    running_outcome_ = best_outcome;
    {
      std::lock_guard lock(mutex_);  // the status shows its numbers on the intact body
      counters_.running_fitness = best_outcome.fitness;
      counters_.running_distance_m = best_outcome.distance_m;
    }
    remember_running();
    return;
  }
  deploy(*best, best_outcome, "intact body: best genome");
}

void Supervisor::start() {
  if (config_.repertoire) {
    try {
      repertoire_.load(archive_, model_hash_, std::string(sim::sim_version()));
      remember_running();
    } catch (const std::exception& e) {
      log::warn("archive.error", {{"what", e.what()}, {"while", "loading the repertoire"}});
    }
    {
      std::lock_guard lock(mutex_);
      counters_.repertoire_entries = static_cast<int>(repertoire_.size());
    }
    log::info("repertoire.loaded", {{"conditions", std::to_string(repertoire_.size())}});
  }
  stop_ = false;
  thread_ = std::thread([this] { run(); });
}

void Supervisor::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (child_) {
    child_->stop(kChildStopGraceMs);
    child_.reset();
  }
  end_recovery(storage::RunStatus::stopped);
}

std::vector<std::int64_t> Supervisor::inject(const models::FaultSet& faults) {
  if (!injector_) throw std::runtime_error("fault injection needs a backend that takes faults (the sim backend)");
  injector_->inject(faults);
  std::vector<std::int64_t> ids;
  for (const models::Fault& f : faults.faults()) {
    ids.push_back(fault_log_.open(FaultLog::Source::injected, f));
    std::lock_guard lock(mutex_);
    ++counters_.injections;
  }
  log::info("fault.injected", {{"faults", faults.to_string()}});
  return ids;
}

bool Supervisor::clear_injected_event(std::int64_t event_id) {
  if (!injector_) return false;
  const std::optional<FaultLog::Key> key = fault_log_.injected_key(event_id);
  if (!key) return false;
  // The injector holds the fault with its parameters; clearing matches target and kind.
  const models::FaultSet injected = injector_->injected();
  for (const models::Fault& f : injected.faults()) {
    if (f.target == key->first && models::fault_kind_name(f.kind) == key->second) {
      clear_injected(models::FaultSet({f}));
      return true;
    }
  }
  return false;
}

Supervisor::ManualDeployment Supervisor::deploy_by_hand(const evolution::Genome& genome,
                                                         std::chrono::milliseconds timeout,
                                                         const std::string& reason) {
  if (!running_thread_) throw std::runtime_error("the supervisor is not running");
  auto done = std::make_shared<std::promise<ManualDeployment>>();
  std::future<ManualDeployment> result = done->get_future();
  {
    std::lock_guard lock(requests_mutex_);
    requests_.push_back([this, genome, done, reason] {
      try {
        const evolution::Outcome outcome = evaluate(genome, condition_);
        deploy(genome, outcome, reason);
        {
          std::lock_guard counters_lock(mutex_);
          ++counters_.manual_deployments;
        }
        done->set_value({evolution::content_hash(genome), condition_.to_string(), outcome});
      } catch (...) {
        done->set_exception(std::current_exception());
      }
    });
  }
  if (result.wait_for(timeout) != std::future_status::ready)
    throw std::runtime_error("the supervisor did not deploy within " + std::to_string(timeout.count()) + " ms");
  return result.get();
}

void Supervisor::run_requests() {
  std::deque<std::function<void()>> requests;
  {
    std::lock_guard lock(requests_mutex_);
    requests.swap(requests_);
  }
  for (auto& request : requests) request();
}

void Supervisor::clear_injected(const models::FaultSet& faults) {
  if (!injector_) throw std::runtime_error("fault injection needs a backend that takes faults (the sim backend)");
  injector_->clear(faults);
  for (const models::Fault& f : faults.faults()) fault_log_.close(FaultLog::Source::injected, FaultLog::key_of(f));
  log::info("fault.injection_cleared", {{"faults", faults.to_string()}});
  // The operator says the body is repaired: the detector starts afresh, and the
  // supervisor thread returns to the intact body (a fault still there is found again).
  detector_.forget_all();
  forget_requested_ = true;
  // ... and its servos calibrated as they were: a correction for an error that is gone
  // would be an error of its own
  std::lock_guard lock(requests_mutex_);
  requests_.push_back([this] {  // calibrated_ is the supervisor thread's
    if (!hardware_ || calibrated_.empty()) return;
    for (const models::Fault& f : calibrated_) {
      hardware_->set_correction(model_->joint_index(f.target), 0);
      fault_log_.close(FaultLog::Source::detected, FaultLog::key_of(f));
      log::info("calibration.cleared", {{"fault", models::to_string(f)}, {"by", "operator"}});
    }
    calibrated_.clear();
    publish_calibration();
  });
}

SupervisorCounters Supervisor::counters() const {
  std::lock_guard lock(mutex_);
  SupervisorCounters c = counters_;
  return c;
}

void Supervisor::set_recovery_config(const RecoveryConfig& next) {
  std::lock_guard lock(mutex_);
  next_config_ = next;
}

void Supervisor::run() {
  running_thread_ = true;
  while (!stop_) {
    try {
      run_requests();
      on_detector_events();
      update_record();
      check_trial();
      recalibrate_weak_by_progress();
      probe_suspected_offsets();
      probe_after_fall();
      trials_after_falls();
      log_overheating();
      poll_child();
    } catch (const std::exception& e) {
      log::error("supervisor.error", {{"what", e.what()}});
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  running_thread_ = false;
  // Requests left are dropped: their waiters get a broken promise, not a late deployment.
  std::lock_guard lock(requests_mutex_);
  requests_.clear();
}

// 5. The offset probe (daemon/offset_probe.hpp): a calibration error makes the walker fall
// (16 of the 20 offsets of matrix M), and the detector names an offset from the torso's
// tilt walking, which other faults show too. Standing, the robot tells: the probe borrows
// the HAL, stands the robot (a stand-up if it is down) and measures its stance.
bool Supervisor::can_probe() const noexcept {
  // (a servo in thermal shutdown is limp: the robot cannot stand on it, and its stance says nothing)
  return hardware_ && config_.offset_probe && probes_this_condition_ < config_.max_probes &&
         detector_.overheated_joints() == 0;
}

std::optional<ProbeResult> Supervisor::probe(const char* why) {
  const LoopStatus s = loop_.status();
  probe_falls_seen_ = falls_.seen();  // a fall before it is the one probed
  ++probes_this_condition_;
  const auto gait = s.mode == LoopMode::running ? loop_.deployed() : nullptr;
  const HalLoan loan(loop_, std::chrono::seconds(2));
  if (!loan) {
    log::warn("probe.skipped", {{"why", "the control loop did not lend its HAL"}});
    return std::nullopt;
  }
  {
    std::lock_guard lock(mutex_);
    ++counters_.probes;
  }
  const OffsetProbeConfig config;
  ProbeResult result;
  std::uint64_t sequence = 0;
  try {
    TrialConfig trial;
    trial.time_scale = loop_.config().time_scale;
    trial.settle_ticks = config.settle_ticks;
    trial.stand_up_timeout_s = 15;  // a robot that cannot stand on this body: the loop takes it back
    RobotTrials trials(*hardware_, model_, trial, truth_);
    trials.set_stop([this] { return stop_.load(); });
    trials.also_observe(probe_observer_);
    if (!stance_predictor_) stance_predictor_ = std::make_unique<StancePredictor>(model_, config);
    result = probe_offsets(trials, *hardware_, *stance_predictor_, config);
    sequence = trials.frame().sequence;
  } catch (const TrialsStopped&) {
    return std::nullopt;
  } catch (const std::exception& e) {
    log::warn("probe.failed", {{"error", e.what()}});
    return std::nullopt;
  }
  log::info("probe.done", {{"why", why}, {"stance_distance", fixed(result.distance_before, 3)},
                           {"found", result.found ? model_->joints[result.found->joint].name + ":offset@" +
                                                        std::to_string(result.found->units)
                                                  : "-"},
                           {"robot_s", fixed(result.robot_s, 1)}, {"tried", result.summary(*model_)}});
  probe_nearest_ = result.found ? std::vector<OffsetHypothesis>{} : result.nearest;
  if (result.found) {
    take_calibration(result, sequence);
  } else if (result.explains_no_offset) {
    offsets_refuted_until_ = sequence + kOffsetWindowTicks;
    dismiss_offset_diagnoses();
  }
  if (gait && loop_.deployed() == gait) restart_gait(gait);
  return result;
}

void Supervisor::probe_after_fall() {
  const LoopStatus s = loop_.status();
  if (falls_.seen() <= probe_falls_seen_) return;
  probe_falls_seen_ = falls_.seen();
  // up and walking again: its stance is the gait's, not the stand pose's
  if (s.mode != LoopMode::fallen || !can_probe()) return;
  probe("a fall");
}

// 6. Falls and stalls no diagnosis explains (daemon/fall_trials.hpp): with nothing
// diagnosed, the walker has fallen `after_falls` times since it was deployed (the probe
// after each fall found no calibration error), or has walked less than `stall_fraction`
// of its predicted pace over the last `stall_s` (the odometry). The robot tries the running
// walker with the corrections the last probe ranked nearest, then the repertoire's walkers,
// on the HAL the loop lends, and the best it measured, if better than the running one's own
// trial, is taken: a correction as a calibration (as the probe's), a walker deployed;
// otherwise the running one walks on from the stand pose.
void Supervisor::trials_after_falls() {
  const FallTrialsConfig& c = config_.fall_trials;
  if (!hardware_ || !c.enabled || !condition_.empty() || !suspected_offsets_.empty() || trial_) return;
  if (fall_sessions_this_condition_ >= c.max_sessions) return;
  const LoopStatus s = loop_.status();
  // the running walker's predicted progress over `seconds` (its evaluation window's pace)
  const auto pace = [&](double seconds) {
    return running_outcome_.distance_m * seconds * loop_.config().rate_hz / evaluation_.ticks;
  };
  const bool fell = falls_.gait_falls() >= deployed_falls_ + static_cast<std::uint64_t>(c.after_falls);
  std::string why = "falls";
  if (!fell) {
    if (!odometry_ || s.mode != LoopMode::running || running_outcome_.distance_m <= 0) return;
    if (running_record().robot_s < c.stall_s) return;
    const std::optional<double> walked = odometry_->distance_over(c.stall_s);
    if (!walked || *walked >= c.stall_fraction * pace(c.stall_s)) return;
    why = "walked " + fixed(*walked, 2) + " m in " + fixed(c.stall_s, 0) + " s, predicted " + fixed(pace(c.stall_s), 2);
  }
  const auto running = loop_.deployed();
  if (!running) return;
  std::vector<FallTrialCandidate> candidates;
  for (const OffsetHypothesis& h : correction_candidates(probe_nearest_, c.correction_pairs, OffsetProbeConfig{}.max_units))
    candidates.push_back({running, 0, h});
  for (FallTrialCandidate& r : fall_trial_candidates(repertoire_, running->hash, c.max_candidates))
    candidates.push_back(std::move(r));
  if (candidates.empty()) return;
  // a correction's name in the log: "ankle_roll_r-21"
  const auto correction_name = [&](const OffsetHypothesis& h) {
    return model_->joints[h.joint].name + (h.units > 0 ? "+" : "") + std::to_string(h.units);
  };
  ++fall_sessions_this_condition_;
  deployed_falls_ = falls_.gait_falls();  // these falls are answered, whatever comes of it
  log::info("fall_trials.start", {{"why", why}, {"falls", std::to_string(s.falls)}, {"running", short_hash(running->hash)},
                                  {"candidates", std::to_string(candidates.size())}, {"walk_s", fixed(c.walk_s, 1)}});
  FallTrialsResult result;
  std::uint64_t sequence = 0;
  {
    const HalLoan loan(loop_, std::chrono::seconds(2));
    if (!loan) {
      log::warn("fall_trials.skipped", {{"why", "the control loop did not lend its HAL"}});
      return;
    }
    {
      std::lock_guard lock(mutex_);
      ++counters_.fall_trial_sessions;
    }
    try {
      TrialConfig trial;
      trial.time_scale = loop_.config().time_scale;
      trial.walk_ticks = static_cast<int>(std::lround(c.walk_s * loop_.config().rate_hz));
      trial.stand_up_timeout_s = 15;  // a robot that cannot stand: the loop takes it back
      RobotTrials trials(*hardware_, model_, trial, truth_);
      trials.set_stop([this] { return stop_.load(); });
      trials.also_observe(probe_observer_);
      result = run_fall_trials(trials, *hardware_, *running, candidates, c, pace(c.walk_s));
      sequence = trials.frame().sequence;
    } catch (const TrialsStopped&) {
      return;
    } catch (const std::exception& e) {
      log::warn("fall_trials.failed", {{"error", e.what()}});
      restart_gait(running);
      return;
    }
  }
  json tried = json::array();
  for (const FallTrial& t : result.tried)
    tried.push_back((t.correction ? correction_name(*t.correction) : short_hash(t.hash)) + ":" +
                    fixed(t.measured.distance_m, 3) + (t.measured.fell ? "F" : ""));
  log::info("fall_trials.done",
            {{"baseline_m", fixed(result.baseline.measured.distance_m, 3)},
             {"baseline_fell", result.baseline.measured.fell ? "yes" : "no"},
             {"best", !result.best                            ? "-"
                      : result.tried[*result.best].correction ? correction_name(*result.tried[*result.best].correction)
                                                              : short_hash(result.tried[*result.best].hash)},
             {"best_m", result.best ? fixed(result.tried[*result.best].measured.distance_m, 3) : "-"},
             {"robot_s", fixed(result.robot_s, 1)}, {"tried", tried.dump()}});
  if (!result.best) {
    restart_gait(running);
    return;
  }
  const FallTrialCandidate& winner = candidates[*result.best];
  if (winner.correction) {
    // the walker walks on with the correction, a calibration as the probe's would be
    const OffsetHypothesis& h = *winner.correction;
    hardware_->set_correction(h.joint, hardware_->correction(h.joint) + h.units);
    ProbeResult found;
    found.found = h;
    restart_gait(running);
    take_calibration(found, sequence, "walking trials");
    {
      std::lock_guard lock(mutex_);
      ++counters_.fall_trial_deployments;
    }
    // A walk tells the size to a few units; the stance, once that near, to the unit
    // (ankle_roll_r 20 off, walked to 16: the probe found the last 4).
    if (can_probe()) probe("a walking trials' correction");
    return;
  }
  const auto& best = winner.controller;
  deploy(best, evaluate(best->genome, condition_),
         "no diagnosis explains its falls or stall: walked farthest of the repertoire's trials on the robot");
  std::lock_guard lock(mutex_);
  ++counters_.fall_trial_deployments;
}

// The detector's offset diagnoses, believed only if the probe does not refute them: a
// stance no offset explains dismisses them, a correction that works replaces them, and
// a probe that could not tell (or not run) leaves them to the recovery as before.
void Supervisor::probe_suspected_offsets() {
  if (suspected_offsets_.empty()) return;
  std::vector<Diagnosis> suspected = std::exchange(suspected_offsets_, {});
  const std::optional<ProbeResult> result = can_probe() ? probe("an offset diagnosis") : std::nullopt;
  if (result && (result->found || result->explains_no_offset)) {
    for (const Diagnosis& d : suspected)
      log::info("diagnosis.dismissed", {{"fault", models::to_string(d.fault)},
                                        {"calibrated", result->found ? "offset probe: the calibration found instead"
                                                                     : "offset probe: no offset explains the stance"}});
    return;
  }
  const std::string why = result ? "it could not tell (" + std::to_string(result->tried.size()) + " tried)" : "not run";
  for (Diagnosis& d : suspected) {
    log::info("diagnosis", {{"fault", models::to_string(d.fault)}, {"confidence", fixed(d.confidence, 2)},
                            {"offset_probe", why}});
    json evidence = json::parse(d.evidence_json);
    evidence["offset_probe"] = why;
    d.evidence_json = evidence.dump();
  }
  admit(std::move(suspected), false);
}

// The gait the loop lent its HAL from starts again from the stand pose, as after a swap
// (resumed mid-stride it would jerk the robot over): a new record, its tilt judged afresh.
void Supervisor::restart_gait(std::shared_ptr<const DeployedController> gait) {
  loop_.deploy(std::move(gait));
  restart_judging();
  begin_record();
}

// A new start of the running gait on the robot (after the probe): its first seconds are
// not its tilt on this body, and not judged.
void Supervisor::restart_judging() {
  if (const auto running = loop_.deployed()) detector_.expect_tilt(tilt_profile(*running));
  detector_.gait_changed();
}

// The robot stood after its stand-up and no calibration error explains its stance: the
// detector's offset diagnoses (made walking, from the torso's tilt, on the leg chain's
// ankle whichever joint it is, and by gaits that fall) are not the robot's. They are
// dropped, and the body is what the other diagnoses say (bench: hip_pitch_l:weak@0.6,
// diagnosed ankle_pitch_l:offset, recovered for an ankle the robot does not have).
void Supervisor::dismiss_offset_diagnoses() {
  bool dismissed = false;
  for (const models::Fault& f : diagnosed_) {
    if (f.kind != models::FaultKind::offset) continue;
    drop_diagnosis(f, "offset probe: no offset explains the stance");
    dismissed = true;
  }
  if (!dismissed) return;
  // (the detector keeps its verdicts: it does not diagnose them again, and their clearing
  // later is one of a dismissed diagnosis)
  std::erase_if(diagnosed_, [](const models::Fault& f) { return f.kind == models::FaultKind::offset; });
  const models::FaultSet condition = condition_of_diagnoses();
  if (condition.to_string() != condition_.to_string()) on_condition_changed(condition);
}

// A calibration error corrected: a diagnosis of its own (fault_events, open while the
// correction stands), and the body the diagnoses described is not the robot's any more:
// every other diagnosis is dropped (the detector starts afresh, and finds what is still
// there), and the robot is back on the intact body's genome.
void Supervisor::take_calibration(const ProbeResult& result, std::uint64_t frame_sequence, const char* by) {
  const OffsetHypothesis& h = *result.found;
  models::Fault fault;
  fault.target = model_->joints[h.joint].name;
  fault.kind = models::FaultKind::offset;
  fault.params = {static_cast<double>(hardware_->correction(h.joint))};
  std::erase_if(calibrated_, [&](const models::Fault& f) { return f.target == fault.target; });
  if (fault_log_.is_open(FaultLog::Source::detected, FaultLog::key_of(fault)))
    fault_log_.close(FaultLog::Source::detected, FaultLog::key_of(fault));
  json tried = json::array();
  for (const ProbeTry& t : result.tried)
    tried.push_back({{"joint", model_->joints[t.hypothesis.joint].name}, {"units", t.hypothesis.units},
                     {"predicted", t.predicted}, {"corrected", t.corrected}, {"fell", t.fell}});
  probe_nearest_.clear();
  const json evidence = {{"frame_sequence", frame_sequence}, {"by", by},
                         {"stance_distance", result.distance_before}, {"tried", tried}};
  fault_log_.open(FaultLog::Source::detected, fault, 1.0, evidence.dump());
  calibrated_.push_back(fault);
  const int units = hardware_->correction(h.joint);  // with any correction it was tried on top of
  log::info("calibration", {{"fault", models::to_string(fault)},
                            {"correction", "commands " + std::to_string(-units) + " units, readings " +
                                               (units > 0 ? "+" : "") + std::to_string(units)}});
  for (const models::Fault& f : diagnosed_) drop_diagnosis(f, "calibration");
  diagnosed_.clear();
  detector_.forget_all();
  // the gait starts again from a stance the error left (the feet where it put them)
  restart_judging();
  publish_calibration();  // first: whoever sees the count sees the correction
  {
    std::lock_guard lock(mutex_);
    ++counters_.calibrations;
    ++counters_.diagnoses;
  }
  robot_records_.clear();  // measured on the body before the correction
  if (!condition_.empty()) {
    on_condition_changed(models::FaultSet());
  } else {
    probes_this_condition_ = 0;
    fall_sessions_this_condition_ = 0;
    begin_record();
  }
}

// A diagnosis made void (the probe's finding, the operator's clearing): its row closed
// (and counted) if open, logged.
void Supervisor::drop_diagnosis(const models::Fault& fault, const std::string& by) {
  if (fault_log_.close(FaultLog::Source::detected, FaultLog::key_of(fault))) {
    std::lock_guard lock(mutex_);
    ++counters_.clearings;
  }
  log::info("fault.cleared", {{"fault", models::to_string(fault)}, {"by", by}});
}

void Supervisor::publish_calibration() {
  std::map<std::string, int> calibration;
  if (hardware_)
    for (int j = 0; j < hal::kJointCount; ++j)
      if (const int units = hardware_->correction(j); units != 0) calibration[model_->joints[j].name] = units;
  std::lock_guard lock(mutex_);
  counters_.calibration = std::move(calibration);
}

void Supervisor::log_overheating() {
  const std::uint32_t hot = detector_.overheated_joints();
  for (int j = 0; j < hal::kJointCount; ++j) {
    const bool now = (hot >> j) & 1u, before = (overheated_ >> j) & 1u;
    if (now && !before)
      log::warn("servo.overheated", {{"joint", model_->joints[j].name},
                                     {"note", "thermal shutdown: limp until it cools; no fault is diagnosed"}});
    else if (!now && before)
      log::info("servo.cooled", {{"joint", model_->joints[j].name}});
  }
  overheated_ = hot;
}

void Supervisor::on_detector_events() {
  bool changed = false;
  if (forget_requested_.exchange(false)) {
    for (const models::Fault& f : diagnosed_) drop_diagnosis(f, "operator");
    diagnosed_.clear();
    suspected_offsets_.clear();
    changed = true;
  }
  std::vector<Diagnosis> believed;
  const auto drop_unrecorded = [&](const FaultLog::Key& key) {  // true if one was waiting
    const auto same = [&](const Diagnosis& d) { return FaultLog::key_of(d.fault) == key; };
    return std::erase_if(believed, same) + std::erase_if(suspected_offsets_, same) > 0;
  };
  for (const DetectorEvent& event : detector_.take_events()) {
    models::Fault fault = detector_.fault_of(event);
    const FaultLog::Key key = FaultLog::key_of(fault);
    if (event.type == DetectorEvent::Type::diagnosed && fault.kind == models::FaultKind::weak) {
      const std::optional<models::Fault> calibrated = calibrate_weak(fault, event.evidence);
      if (!calibrated) continue;  // dismissed: neither recorded nor recovered for (nor its clearing)
      fault = *calibrated;
    }
    // an offset judged on frames up to a stance the probe found no offset in (the tilt
    // window reaches back kOffsetWindowTicks): dismissed as those the probe dropped
    if (event.type == DetectorEvent::Type::diagnosed && fault.kind == models::FaultKind::offset &&
        event.frame_sequence <= offsets_refuted_until_) {
      log::info("diagnosis.dismissed", {{"fault", models::to_string(fault)},
                                        {"calibrated", "offset probe: no offset explains the stance"}});
      continue;
    }
    if (event.type == DetectorEvent::Type::diagnosed) {
      std::string evidence = detector_.evidence_json(event);
      drop_unrecorded(key);
      // an offset is the torso's tilt on a flat foot, which a struggling gait shows too
      // (the bench's hip_pitch_r:weak@0.3: ankle_pitch_l:offset@6 0.8 s after the weak
      // diagnosis): the robot's stance says first whether it is one (5.)
      const bool suspected = fault.kind == models::FaultKind::offset && can_probe();
      log::info(suspected ? "diagnosis.suspected" : "diagnosis",
                {{"fault", models::to_string(fault)}, {"confidence", fixed(event.confidence, 2)},
                 {"frame", std::to_string(event.frame_sequence)}, {"evidence", evidence}});
      (suspected ? suspected_offsets_ : believed).push_back({fault, event.confidence, std::move(evidence)});
      if (suspected) continue;
    } else {
      const bool unrecorded = drop_unrecorded(key);
      if (!fault_log_.close(FaultLog::Source::detected, key) && !unrecorded) continue;  // a dismissed diagnosis
      {
        std::lock_guard lock(mutex_);
        ++counters_.clearings;
      }
      log::info("fault.cleared", {{"fault", key.first + ":" + key.second}});
      std::erase_if(diagnosed_, [&](const models::Fault& f) { return f.target == fault.target && f.kind == fault.kind; });
    }
    changed = true;
  }
  admit(std::move(believed), changed);
}

// Diagnoses believed: the body condition they make with the others, and their fault_events
// rows once the repertoire's answer for it is on the robot.
void Supervisor::admit(std::vector<Diagnosis> diagnoses, bool changed) {
  for (const Diagnosis& d : diagnoses) diagnosed_.push_back(d.fault);
  const auto record = [&] {
    for (Diagnosis& d : diagnoses) {
      fault_log_.open(FaultLog::Source::detected, d.fault, d.confidence, std::move(d.evidence_json));
      std::lock_guard lock(mutex_);
      ++counters_.diagnoses;
    }
    diagnoses.clear();
  };
  if (!changed && diagnoses.empty()) return;
  const models::FaultSet condition = condition_of_diagnoses();
  if (condition.to_string() == condition_.to_string()) return record();
  on_condition_changed(condition, record);
}

// Several faults at once are one body condition. Of two that contradict each other (limp,
// then locked on one joint, before the limp verdict has cleared), the newer diagnosis is
// the detector's better view: it stays, the older one is left out.
models::FaultSet Supervisor::condition_of_diagnoses() const {
  models::FaultSet condition;
  for (auto it = diagnosed_.rbegin(); it != diagnosed_.rend(); ++it) {
    const models::Fault& f = *it;
    try {
      const models::FaultSet next = condition.with(models::FaultSet({f}));
      models::validate_faults(*model_, next);
      condition = next;
    } catch (const models::FaultError& e) {
      log::warn("diagnosis.ignored", {{"fault", models::to_string(f)}, {"why", e.what()}});
    }
  }
  return condition;
}

namespace {
// One servo's mean |load| and share of ticks at its limit over an evaluation, after its
// first seconds.
class LoadMeter final : public sim::TickObserver {
 public:
  LoadMeter(int joint, int skip_ticks) : joint_(joint), skip_(skip_ticks) {}
  void on_tick(const sim::SimState& state, const sim::ServoTargets&) override {
    if (skip_ > 0) {
      --skip_;
      return;
    }
    const double load = std::abs(state.servo_load(joint_));
    sum_ += load;
    saturated_ += load >= sim::kSaturatedLoad;
    ++n_;
  }
  int ticks() const noexcept { return n_; }
  double mean() const noexcept { return n_ > 0 ? sum_ / n_ : 0.0; }
  double saturated_fraction() const noexcept { return n_ > 0 ? static_cast<double>(saturated_) / n_ : 0.0; }

 private:
  int joint_, skip_;
  double sum_ = 0;
  int saturated_ = 0, n_ = 0;
};

models::Fault with_factor(models::Fault weak, int tenth) {
  weak.params = {tenth / 10.0};
  return weak;
}

// The weak factors tenth / 10 of `weak`, tenth 1 .. `last` (10: `weak` gone, the servo at
// full strength), each as the body it makes of `others`: `score` gives a body's gap to what
// the robot showed (none: not a candidate), and the lowest gap below `bound` by more than
// `margin` wins. A contradictory body (the joint is also something else) is not a
// candidate. The winning tenth, if any.
std::optional<int> sweep_weak_factor(const models::Fault& weak, const models::FaultSet& others, int last,
                                     double bound, double margin,
                                     const std::function<std::optional<double>(const models::FaultSet&)>& score) {
  std::optional<int> best;
  double best_gap = bound;
  for (int tenth = 1; tenth <= last; ++tenth) {
    try {
      const models::FaultSet body = tenth == 10 ? others : others.with(models::FaultSet({with_factor(weak, tenth)}));
      const std::optional<double> gap = score(body);
      if (gap && *gap < best_gap - margin) {
        best_gap = *gap;
        best = tenth;
      }
    } catch (const std::exception&) {
      // a contradictory body: this factor is not a candidate
    }
  }
  return best;
}

}  // namespace

// The detector's torque factor of a weak servo comes from the share of ticks at its
// limit alone, a coarse estimate (off by up to 0.4 for the walker). How a weak servo's
// load is spread depends on its factor through the gait: so the running controller is
// simulated on the diagnosed body with the servo at each factor 0.1 .. 0.9, and at full
// strength, and the factor whose simulated mean |load| and share at the limit (after the
// first 2 s, until the end or a fall) are nearest the diagnosis window's (the sum of both
// differences) is the diagnosis's; full strength nearest: the gait's own strain, no fault
// (docs/daemon.md, "Recovery"). About 0.4 s of one core.
std::optional<models::Fault> Supervisor::calibrate_weak(const models::Fault& weak, const Evidence& observed) {
  const int joint = model_->joint_index(weak.target);
  if (!running_ || joint < 0) return weak;
  const auto tenth = sweep_weak_factor(
      weak, condition_.without(models::FaultSet({weak})), 10, 1e300, 0,
      [&](const models::FaultSet& body) -> std::optional<double> {
        LoadMeter meter(joint, static_cast<int>(2 * model_->world.control_hz));
        evaluate(*running_, body, &meter);  // cached: the recovery evaluates it on the body chosen
        if (meter.ticks() == 0) return std::nullopt;  // fell at once
        return std::abs(meter.mean() - observed.mean_abs_load) +
               std::abs(meter.saturated_fraction() - observed.saturated_fraction);
      });
  const std::optional<models::Fault> best =
      !tenth ? std::optional(weak) : *tenth == 10 ? std::nullopt : std::optional(with_factor(weak, *tenth));
  if (best != weak)
    log::info(best ? "diagnosis.calibrated" : "diagnosis.dismissed",
              {{"fault", models::to_string(weak)}, {"calibrated", best ? models::to_string(*best) : "the gait's own strain"},
               {"observed_mean_load", fixed(observed.mean_abs_load, 3)},
               {"observed_saturated", fixed(observed.saturated_fraction, 3)}});
  return best;
}

// The load calibration above reads the servo against the running genome's gait from the
// start pose; on the robot, mid-walk, the same servo can be weaker than that says (the
// bench's ankle_pitch_r:weak@0.3, calibrated @0.6, where the walker is predicted to walk
// 0.96 m: it walked backwards, and nothing was swapped, the repertoire's walker for @0.3
// never looked up). Every trial_s of the running genome's record on the body with no swap
// on trial: if it walked on the robot less than trial_shortfall of what it is predicted to
// walk there (a walker's prediction), each weak factor of the condition is chosen again:
// the one 0.1 .. 0.9 on which the running genome's simulated distance is nearest the
// robot's measured progress (per evaluation_s). A changed factor is a new condition (the
// repertoire's answer, the child); at most two changes per recovery.
void Supervisor::recalibrate_weak_by_progress() {
  if (trial_ || !running_ || condition_.empty() || recalibrations_ >= 2) return;
  const RecoveryPolicyConfig policy = this->policy();
  const RobotRecord record = running_record();
  if (!record.measured_m) return;
  if (record.robot_s < progress_from_s_) progress_from_s_ = progress_from_m_ = 0;  // a new record
  const double span_s = record.robot_s - progress_from_s_;
  if (span_s < policy.trial_s) return;
  const double measured = (*record.measured_m - progress_from_m_) * policy.evaluation_s / span_s;
  progress_from_s_ = record.robot_s;
  progress_from_m_ = *record.measured_m;
  const bool walks_predicted = !running_outcome_.fell && running_outcome_.distance_m >= policy.walking_m;
  if (!walks_predicted || measured >= policy.trial_shortfall * running_outcome_.distance_m) return;
  std::vector<models::Fault> faults = condition_.faults();
  bool changed = false;
  for (models::Fault& weak : faults) {
    if (weak.kind != models::FaultKind::weak || weak.params.empty()) continue;
    const auto tenth = sweep_weak_factor(weak, condition_.without(models::FaultSet({weak})), 9,
                                         std::abs(running_outcome_.distance_m - measured), 1e-9,
                                         [&](const models::FaultSet& body) -> std::optional<double> {
                                           return std::abs(evaluate(*running_, body).distance_m - measured);
                                         });
    if (!tenth || *tenth / 10.0 == weak.params[0]) continue;
    const models::Fault recalibrated = with_factor(weak, *tenth);
    // A factor is chosen only if it explains what the robot did: the robot not short of the
    // running genome's prediction there either. Nearest is not enough (knee_l:weak@0.3, the
    // repertoire's walker measured at 0.2 m per 20 s: every factor predicts 0.6 m or more;
    // read as @0.1, the recovery put standers in its place).
    const models::FaultSet body =
        condition_.without(models::FaultSet({weak})).with(models::FaultSet({recalibrated}));
    const double there = evaluate(*running_, body).distance_m;  // cached by the sweep
    if (there > 0 && measured < policy.trial_shortfall * there) {
      log::info("diagnosis.recalibration_skipped",
                {{"fault", models::to_string(weak)}, {"nearest", models::to_string(recalibrated)},
                 {"measured_m", fixed(measured)}, {"predicted_there_m", fixed(there)}, {"over_s", fixed(span_s, 1)},
                 {"note", "no factor explains the progress measured"}});
      continue;
    }
    log::info("diagnosis.recalibrated",
              {{"fault", models::to_string(weak)}, {"recalibrated", models::to_string(recalibrated)},
               {"measured_m", fixed(measured)}, {"predicted_m", fixed(running_outcome_.distance_m)},
               {"over_s", fixed(span_s, 1)}});
    for (models::Fault& d : diagnosed_)
      if (d.target == weak.target && d.kind == weak.kind) d = recalibrated;
    weak = recalibrated;
    changed = true;
  }
  if (!changed) return;
  ++recalibrations_;
  on_condition_changed(models::FaultSet(faults));
}

void Supervisor::end_recovery(storage::RunStatus status) {
  std::optional<std::int64_t> run;
  {
    std::lock_guard lock(mutex_);
    run = counters_.recover_run;
  }
  if (!run) return;
  try {
    std::optional<std::string> best;
    if (running_) best = evolution::content_hash(*running_);
    archive_.end_run(*run, status, best);
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
  {
    // after the archive's row: whoever sees no recovery in the status sees the run ended
    std::lock_guard lock(mutex_);
    counters_.recover_run.reset();
    counters_.child_pid.reset();
  }
  log::info("recovery.end", {{"run", std::to_string(*run)}, {"status", storage::to_string(status)}});
}

void Supervisor::on_condition_changed(const models::FaultSet& condition, const std::function<void()>& after_reaction) {
  // The running genome's record on the robot is of the true body, whatever the diagnosis
  // says: it starts again with the first diagnosis of a fault, not with each refinement.
  if (condition_.empty() || condition.empty()) robot_records_.clear();  // a new recovery, or none
  if (condition_.empty()) {
    begin_record();
    recalibrations_ = 0;
  }
  progress_from_s_ = progress_from_m_ = 0;
  probes_this_condition_ = 0;
  fall_sessions_this_condition_ = 0;
  condition_ = condition;
  trial_.reset();
  rejected_.clear();
  {
    std::lock_guard lock(mutex_);
    counters_.condition = condition.to_string();
  }
  // 0. at once: the repertoire's answer, known in advance; then the bookkeeping
  deploy_from_repertoire(condition);
  if (after_reaction) after_reaction();
  if (child_) {
    child_->stop(kChildReplaceGraceMs);
    child_.reset();
  }
  end_recovery(storage::RunStatus::stopped);
  {
    std::lock_guard lock(mutex_);  // a reloaded configuration starts with a new recovery
    if (next_config_) {
      next_config_->work_dir = config_.work_dir;
      next_config_->regait_binary = config_.regait_binary;
      config_ = *std::exchange(next_config_, std::nullopt);
    }
  }
  // the running gait's residual on the new body (until something else is deployed)
  if (const auto running = loop_.deployed()) detector_.expect_tilt(tilt_profile(*running));
  if (condition.empty()) {
    log::info("recovery.intact", {{"note", "faults cleared: back to the best intact-body genome"}});
    deploy_intact(running_);
    return;
  }
  // 1. instant: how the running genome does on the damaged body, and the archive's best
  if (running_) {
    running_outcome_ = evaluate(*running_, condition);
    judge_tilt_for(evolution::content_hash(*running_), running_outcome_);
  }
  log::info("recovery.start", {{"condition", condition.to_string()},
                               {"running_fitness", running_ ? fixed(running_outcome_.fitness) : "-"},
                               {"running_distance_m", running_ ? fixed(running_outcome_.distance_m) : "-"}});
  if (running_) archive_evaluation(*running_, condition, running_outcome_);
  {
    std::lock_guard lock(mutex_);
    counters_.running_fitness = running_outcome_.fitness;
    counters_.running_distance_m = running_outcome_.distance_m;
  }
  // the genome a repertoire swap replaced, weighed again on the body as diagnosed
  if (trial_) {
    const evolution::Genome replaced = trial_->replaced;
    consider(replaced, "fault " + condition.to_string() + ": the genome the repertoire's replaced", true);
  }
  for (const evolution::Genome& g : archived_candidates(condition, 3)) consider(g, "fault " + condition.to_string() + ": archived genome", true);

  // 2. the evolution child
  try {
    json config = {{"faults", condition.to_string()}, {"budget_minutes", config_.budget_minutes},
                   {"margin", config_.margin}, {"running_genome", running_ ? evolution::content_hash(*running_) : ""}};
    storage::NewRun run;
    run.kind = storage::RunKind::recover;
    run.config_json = config.dump();
    run.body_condition_id = condition_id(condition);
    run.seed = config_.seed;
    const auto id = archive_.start_run(run);
    std::lock_guard lock(mutex_);
    counters_.recover_run = id;
    ++counters_.recoveries;
  } catch (const std::exception& e) {
    log::warn("archive.error", {{"what", e.what()}});
  }
  start_child();
}

RecoveryPolicyConfig Supervisor::policy() const {
  RecoveryPolicyConfig policy;
  policy.margin_m = config_.margin;
  return policy;
}

void Supervisor::consider(const evolution::Genome& genome, const std::string& reason, bool instant) {
  const evolution::Outcome o = evaluate(genome, condition_);
  archive_evaluation(genome, condition_, o);
  if (running_ && evolution::content_hash(genome) == evolution::content_hash(*running_)) return;
  const RecoveryPolicyConfig policy = this->policy();
  // the running genome as the robot has shown it on this body, where it has had the time
  const evolution::Outcome running = as_observed(running_outcome_, running_record(), policy);
  const std::string hash = evolution::content_hash(genome);
  if (std::find(rejected_.begin(), rejected_.end(), hash) != rejected_.end()) return;  // the robot said no
  if (static_cast<int>(rejected_.size()) >= policy.max_trials) return;  // bounded trials on the robot
  if (!running_ || should_deploy(as_walked(hash, o), running, instant, policy)) {
    std::optional<Trial> trial;
    if (running_) trial = Trial{*running_, running_outcome_, running_record(), hash, o.distance_m};
    deploy(genome, o, reason);
    trial_ = std::move(trial);
    return;
  }
  log::debug("recovery.candidate_kept_out", {{"genome", short_hash(evolution::content_hash(genome))},
                                             {"distance_m", fixed(o.distance_m)}, {"fell", o.fell ? "true" : "false"},
                                             {"running_distance_m", fixed(running.distance_m)},
                                             {"running_fell", running.fell ? "true" : "false"}, {"reason", reason}});
}

// After a recovery swap, the robot itself: once the new genome has run trial_s (or fell
// where the one it replaced did not), its measured progress against the prediction and
// against the replaced genome's. A swap that did worse on both is undone, and that genome
// is not tried again on this body; after max_trials reverts the running genome stays.
void Supervisor::check_trial() {
  if (!trial_) return;
  const RecoveryPolicyConfig policy = this->policy();
  const RobotRecord now = running_record();
  TrialMeasurement m;
  m.robot_s = now.robot_s;
  m.measured_m = now.measured_m.value_or(trial_->predicted_m * now.robot_s / policy.evaluation_s);
  m.fell = now.falls > 0;
  m.predicted_m = trial_->predicted_m;
  const RobotRecord& before = trial_->replaced_record;
  m.previous_known = before.robot_s >= policy.trial_s;
  // the replaced genome's falls on the robot; where it ran too briefly to be measured, its
  // prediction (a walker the fault fells is not a genome that stays up)
  m.previous_fell = before.falls > 0 || (!m.previous_known && trial_->replaced_outcome.fell);
  if (m.previous_known)
    m.previous_rate_m_s = before.measured_m ? *before.measured_m / before.robot_s
                                            : trial_->replaced_outcome.distance_m / policy.evaluation_s;
  const TrialVerdict verdict = judge_trial(m, policy);
  if (verdict == TrialVerdict::undecided) return;
  log::info("recovery.trial", {{"genome", short_hash(trial_->candidate_hash)}, {"verdict", to_string(verdict)},
                               {"robot_s", fixed(m.robot_s, 1)}, {"measured_m", fixed(m.measured_m)},
                               {"predicted_m", fixed(m.predicted_m * m.robot_s / policy.evaluation_s)},
                               {"fell", m.fell ? "true" : "false"},
                               {"previous_m_per_s", m.previous_known ? fixed(m.previous_rate_m_s, 4) : "-"}});
  Trial trial = std::move(*trial_);
  trial_.reset();
  if (verdict == TrialVerdict::keep) return;
  rejected_.push_back(trial.candidate_hash);
  {
    std::lock_guard lock(mutex_);
    ++counters_.reverts;
  }
  deploy(trial.replaced, trial.replaced_outcome, "fault " + condition_.to_string() + ": reverted, the robot walked " +
                                                     short_hash(trial.candidate_hash) + " worse");
}

void Supervisor::start_child() {
  std::optional<std::int64_t> run;
  {
    std::lock_guard lock(mutex_);
    run = counters_.recover_run;
  }
  EvolutionChildSettings settings;
  settings.regait_binary = config_.regait_binary;
  settings.nice = config_.child_nice;
  settings.threads = config_.child_threads;
  settings.population = config_.population;
  settings.seed_variants = config_.seed_variants;
  settings.seed = config_.seed;
  settings.max_restarts = config_.max_restarts;
  settings.restart_backoff_s = config_.restart_backoff_s;
  settings.hang_timeout_s = config_.hang_timeout_s;
  settings.budget_minutes = config_.budget_minutes;
  EvolutionTask task;
  task.dir = config_.work_dir + "/recover-" + (run ? std::to_string(*run) : "x");
  task.condition = condition_;
  task.evaluation = evaluation_;
  task.archive_path = archive_.path();
  // seeds: the running genome and the archive's best for nearby conditions, at each start
  task.seeds = [this, condition = condition_] {
    std::vector<evolution::Genome> genomes;
    if (running_) genomes.push_back(*running_);
    for (auto& g : archived_candidates(condition, 3)) genomes.push_back(std::move(g));
    return genomes;
  };
  EvolutionChild::Report report;
  child_ = std::make_unique<EvolutionChild>(settings, std::move(task), report);
  take_child_report(report);
}

void Supervisor::take_child_report(const EvolutionChild::Report& report) {
  {
    std::lock_guard lock(mutex_);
    counters_.child_starts += report.starts;
    counters_.child_restarts += report.restarts;
    counters_.child_failures += report.failures;
    counters_.verified += static_cast<int>(report.improvements.size());
    counters_.child_pid = child_ ? child_->pid() : std::nullopt;
  }
  for (const evolution::Genome& genome : report.improvements)
    consider(genome, "fault " + condition_.to_string() + ": recovery evolution improvement", false);
  if (child_ && child_->done()) {
    const bool crashed = child_->state() == EvolutionChild::State::crashed;
    child_.reset();
    end_recovery(crashed ? storage::RunStatus::crashed : storage::RunStatus::finished);
  }
}

void Supervisor::poll_child() {
  if (!child_) {
    detector_.wait_for_events(50);  // a diagnosis wakes the supervisor at once
    return;
  }
  EvolutionChild::Report report;
  child_->poll(50, detector_.wakeup_fd(), report);
  detector_.consume_wakeup();
  take_child_report(report);
}

}  // namespace regait::daemon
