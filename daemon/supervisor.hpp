// The supervisor (DESIGN.md section 2, docs/daemon.md "Recovery"): turns the detector's
// diagnoses into a body condition and recovers the gait on it.
//   0. at once: the repertoire's genome for the nearest condition (daemon/repertoire.hpp),
//      known in advance, if it beats what the running genome is known to do there;
//   1. instant: the archive's best genomes for that condition or the nearest ones,
//      re-checked in simulation on the damaged model; the best is hot-swapped if it
//      beats the running controller there;
//   2. a `regait evolve` child (nice 19) on the damaged model, seeded with the running
//      genome and those archived ones, within a time budget; its JSON lines are read
//      from a pipe;
//   3. every improvement it reports is re-checked on the damaged model and hot-swapped
//      if it serves that body better than the running controller (RecoveryPolicy: no
//      fall before distance, never a stander for a walker; a `deployments` row);
//   4. the robot itself: each swap on trial (kept or reverted by what the odometry
//      measured), what it showed of each genome kept for the rest of the recovery, and a
//      weak factor its progress contradicts chosen again (a new condition);
//   5. after a fall, while the robot is down, and before the detector's offset diagnosis
//      is believed: the offset probe (daemon/offset_probe.hpp) on the HAL the loop lends,
//      once the robot stands; a calibration error it finds is corrected in the HAL,
//      recorded as a diagnosis, and the body is the intact one again (every other
//      diagnosis starts afresh); a stance no offset explains dismisses the suspicion;
//   6. a walker that keeps falling or stalls with nothing diagnosed: the repertoire's
//      walkers tried on the robot, the best it measured deployed (daemon/fall_trials.hpp).
// The child, its line protocol and its restarts are daemon/evolution_child.hpp.
// A child that crashes or hangs is logged and restarted with back-off; a condition that
// clears returns to the best genome for the intact body. Diagnoses, clearings and
// injections go to `fault_events` (daemon/fault_log.hpp); each recovery is a run of kind
// 'recover'.
//
// Threads: its own (start/stop); inject/clear and the counters from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/bounded_cache.hpp"
#include "daemon/control_loop.hpp"
#include "daemon/detector.hpp"
#include "daemon/evolution_child.hpp"
#include "daemon/fall_ledger.hpp"
#include "daemon/fall_trials.hpp"
#include "daemon/fault_log.hpp"
#include "daemon/offset_probe.hpp"
#include "daemon/odometry.hpp"
#include "daemon/recovery_policy.hpp"
#include "daemon/repertoire.hpp"
#include "evolution/evaluator.hpp"
#include "hal/fault_injector.hpp"
#include "models/fault_set.hpp"
#include "sim/evaluation.hpp"
#include "storage/archive.hpp"

namespace regait::daemon {

struct RecoveryConfig {
  double budget_minutes = 10.0;   // wall minutes of evolution per recovery (all restarts)
  double margin = 0.02;           // m in 20 s an evolved candidate must walk farther by (RecoveryPolicy)
  int child_threads = 1;          // evolution threads of the child
  int child_nice = 19;
  int population = 0;             // 0: the evolution preset's
  std::uint64_t seed = 1;         // the child's --seed (restarts add their count)
  int max_restarts = 5;           // per recovery
  double restart_backoff_s = 1.0; // doubles on every restart, at most 60 s
  double hang_timeout_s = 60.0;   // a child silent on both pipes this long is killed
  // The repertoire (daemon/repertoire.hpp): on a diagnosis, its genome for the nearest
  // condition is deployed at once if it serves that body better than the running one.
  bool repertoire = true;
  double repertoire_max_param_distance = 0.15;
  // A repertoire file (docs/repertoire.md) imported into the archive at start; "" = the
  // model's shipped one (models/repertoire/<model>.json beside the model file), if any.
  std::string repertoire_file;
  // The child's warm start (evolution.seed_variants): share of its initial population made
  // of variants of the seeds (the running genome, the nearest conditions' best).
  double seed_variants = 0.0;
  // The offset probe after a fall (needs the HAL: Supervisor::set_hardware); at most
  // max_probes per body condition.
  bool offset_probe = true;
  int max_probes = 2;
  // Falls and stalls no diagnosis explains: the repertoire's walkers tried on the robot
  // (daemon/fall_trials.hpp; needs the HAL too).
  FallTrialsConfig fall_trials;
  std::string regait_binary;      // the program to run as `regait evolve`
  std::string work_dir;           // child output directories, seed genomes, config
};

struct SupervisorCounters {
  int diagnoses = 0;        // fault_events written from the detector
  int clearings = 0;
  int deployments = 0;
  int verified = 0;         // child improvements re-checked
  int child_starts = 0;
  int child_restarts = 0;   // starts after a crash or hang
  int child_failures = 0;   // crashes and hangs seen
  int recoveries = 0;       // recover runs started (one per new body condition)
  int injections = 0;       // faults injected by hand (CLI or API)
  int manual_deployments = 0;
  int reverts = 0;          // swaps the robot walked worse than predicted and than before: undone
  int repertoire_deployments = 0;  // repertoire genomes deployed on a diagnosis, before any simulation
  int repertoire_entries = 0;      // body conditions the repertoire holds a genome for
  int probes = 0;                  // offset probes run
  int calibrations = 0;            // calibration errors they found and corrected
  int fall_trial_sessions = 0;     // sessions of repertoire trials after falls or stalls no diagnosis explains
  int fall_trial_deployments = 0;  // ... whose best was taken (a walker deployed, a correction kept)
  std::map<std::string, int> calibration;  // the HAL's corrections: joint -> units it reaches command + (none: {})
  std::string condition;    // the body condition being recovered ("" intact)
  std::string running_genome;
  double running_fitness = 0;   // on that condition
  double running_distance_m = 0;
  std::optional<std::int64_t> recover_run;
  std::optional<pid_t> child_pid;
};

class Supervisor {
 public:
  Supervisor(std::shared_ptr<const models::RobotModel> model, storage::Archive& archive, ControlLoop& loop,
             Detector& detector, hal::FaultInjector* injector, sim::EvaluationConfig evaluation,
             RecoveryConfig config);
  ~Supervisor();

  // Deploys the best genome for the intact body (archive, else `fallback_genome`).
  void deploy_intact(const std::optional<evolution::Genome>& fallback_genome);
  void start();
  void stop();  // stops the child (SIGTERM, then SIGKILL), ends the recovery run

  // Injections through the FaultInjector (the SimHal), recorded in fault_events (source 'injected'); returns
  // the fault_events ids, one per fault.
  std::vector<std::int64_t> inject(const models::FaultSet& faults);
  void clear_injected(const models::FaultSet& faults);
  // Clears the injection recorded as fault_events row `event_id`; false if that row is
  // not an injection still active.
  bool clear_injected_event(std::int64_t event_id);

  // Deploys `genome` by hand (an operator's choice: no fitness check), on the supervisor
  // thread, which owns the running genome; waits for it at most `timeout`. Throws
  // std::runtime_error if the supervisor does not run or does not answer in time.
  struct ManualDeployment {
    std::string genome_hash;
    std::string condition;        // the body condition it was evaluated on
    evolution::Outcome outcome;   // on that condition
  };
  ManualDeployment deploy_by_hand(const evolution::Genome& genome, std::chrono::milliseconds timeout,
                                  const std::string& reason = "by hand (api)");

  SupervisorCounters counters() const;
  // The robot's own odometry (may be null: then only falls are measured on the robot).
  // Before start(); it must outlive the supervisor.
  void set_odometry(const Odometry* odometry) noexcept { odometry_ = odometry; }
  // The HAL for the offset probe after a fall (may be null: no probe), `truth` the SimHal
  // behind it (may be null: for the log's ground truth only), `odometry` an observer of the
  // probe's frames (may be null: the daemon's odometry, which follows the robot meanwhile).
  // Before start(); all must outlive the supervisor.
  void set_hardware(hal::HardwareComponent* hardware, const hal::SimHal* truth, FrameObserver* odometry) noexcept {
    hardware_ = hardware;
    truth_ = truth;
    probe_observer_ = odometry;
  }
  // Any thread (SIGHUP reload): `next` is used from the next recovery on; a recovery
  // under way keeps the settings it started with. work_dir and regait_binary are kept.
  void set_recovery_config(const RecoveryConfig& next);
  // The outcome of `genome` on `faults` (cached; deterministic). With an observer the
  // evaluation is run whatever the cache holds (the observer sees its ticks).
  evolution::Outcome evaluate(const evolution::Genome& genome, const models::FaultSet& faults,
                              sim::TickObserver* observer = nullptr);

 private:
  // A detector diagnosis not yet recorded in fault_events (that waits for the answer on
  // the robot) or, for an offset, not yet believed (the probe checks it first).
  struct Diagnosis {
    models::Fault fault;
    double confidence;
    std::string evidence_json;
  };

  void run();
  void run_requests();
  void on_detector_events();
  // The diagnoses believed (and `changed`: others cleared) make the body condition.
  void admit(std::vector<Diagnosis> diagnoses, bool changed);
  // after_reaction: run once the repertoire's answer is on the robot (the archive writes)
  void on_condition_changed(const models::FaultSet& condition, const std::function<void()>& after_reaction = {});
  void start_child();
  void poll_child();
  void take_child_report(const EvolutionChild::Report& report);
  void end_recovery(storage::RunStatus status);
  // A `weak` diagnosis with its torque factor calibrated by simulation; none when the
  // servo at full strength explains the load best (the gait's own strain).
  std::optional<models::Fault> calibrate_weak(const models::Fault& weak, const Evidence& observed);
  // ... and again once the robot has shown what the running genome does on the body: a
  // genome predicted to walk there that walks less than half of it on the robot says the
  // servo is weaker than its load said (below).
  void recalibrate_weak_by_progress();
  void consider(const evolution::Genome& genome, const std::string& reason, bool instant);
  void deploy(const evolution::Genome& genome, const evolution::Outcome& outcome, const std::string& reason);
  void deploy(std::shared_ptr<const DeployedController> controller, const evolution::Outcome& outcome,
              const std::string& reason);
  void deploy_from_repertoire(const models::FaultSet& condition);
  void remember_running();
  void begin_record();   // a new record (a deployment, a first diagnosis)
  void start_record();   // takes the loop's counts now, or once a fallen robot is up
  void update_record();
  void check_trial();
  void log_overheating();  // a servo's thermal shutdown and its end, as the detector saw them
  // 5. above. probe(): the probe on the lent HAL, its finding taken (take_calibration) or
  // its refutation (dismiss_offset_diagnoses); none if it could not run. A gait running
  // when it began starts again from the stand pose after it.
  std::optional<ProbeResult> probe(const char* why);
  void probe_after_fall();
  void probe_suspected_offsets();
  bool can_probe() const noexcept;
  void trials_after_falls();  // 6. above
  void restart_judging();
  void restart_gait(std::shared_ptr<const DeployedController> gait);
  // `by`: what found it (the evidence's "by")
  void take_calibration(const ProbeResult& result, std::uint64_t frame_sequence, const char* by = "offset probe");
  void dismiss_offset_diagnoses();
  void drop_diagnosis(const models::Fault& fault, const std::string& by);
  models::FaultSet condition_of_diagnoses() const;
  void publish_calibration();
  RobotRecord running_record() const;
  // The deployment rules (recovery_policy.hpp) with this supervisor's margin.
  RecoveryPolicyConfig policy() const;
  TiltProfile tilt_profile(const DeployedController& controller);
  void judge_tilt_for(const std::string& genome_hash, const evolution::Outcome& outcome);
  std::int64_t condition_id(const models::FaultSet& faults);
  void archive_evaluation(const evolution::Genome& genome, const models::FaultSet& faults,
                          const evolution::Outcome& outcome);
  std::vector<evolution::Genome> archived_candidates(const models::FaultSet& faults, int limit);

  std::shared_ptr<const models::RobotModel> model_;
  std::string model_hash_;
  storage::Archive& archive_;
  ControlLoop& loop_;
  Detector& detector_;
  hal::FaultInjector* injector_;  // null: no injection (real servos)
  sim::EvaluationConfig evaluation_;
  RecoveryConfig config_;

  FaultLog fault_log_;
  mutable std::mutex mutex_;  // counters_, the cache below
  SupervisorCounters counters_;
  BoundedCache<evolution::Outcome> outcomes_{4096};      // hash + "|" + condition
  std::optional<RecoveryConfig> next_config_;           // set_recovery_config, taken by a new recovery

  // supervisor thread only
  std::uint32_t overheated_ = 0;  // detector_.overheated_joints() as last logged
  std::vector<models::Fault> diagnosed_;
  models::FaultSet condition_;
  std::optional<evolution::Genome> running_;
  evolution::Outcome running_outcome_;
  // the loop's tick and fall counts when the running genome began on this body: its record
  std::uint64_t record_ticks_ = 0, record_falls_ = 0;
  FallLedger falls_;  // each fall put down to the heat or to the gait (update_record)
  std::uint64_t heat_falls_logged_ = 0;
  double record_forward_m_ = 0;
  OdometryMark record_mark_;
  bool record_waits_for_running_ = false;  // started while fallen: begins when the robot runs again
  bool fall_excused_ = false;              // this record's first-seconds fall was put down to the one before
  // recalibrate_weak_by_progress(): where in the record its last judgement was (robot s,
  // measured m), and the changes it made since the first diagnosis
  double progress_from_s_ = 0, progress_from_m_ = 0;
  int recalibrations_ = 0;
  // A recovery swap on trial on the robot: what it replaced, to go back to.
  struct Trial {
    evolution::Genome replaced;
    evolution::Outcome replaced_outcome;
    RobotRecord replaced_record;
    std::string candidate_hash;
    double predicted_m = 0;
  };
  std::optional<Trial> trial_;
  std::vector<std::string> rejected_;  // genomes reverted on this body condition
  // What the robot showed of each genome it ran for trial_s or more since the first
  // diagnosis (the true body does not change when the diagnosis is refined): a candidate
  // the robot has walked is weighed as it walked (as_observed), not only as predicted.
  std::map<std::string, RobotRecord> robot_records_;
  evolution::Outcome as_walked(const std::string& genome_hash, const evolution::Outcome& predicted) const;
  const Odometry* odometry_ = nullptr;
  Repertoire repertoire_;
  std::unique_ptr<EvolutionChild> child_;  // the recovery's evolution (none: no recovery runs)
  hal::HardwareComponent* hardware_ = nullptr;  // set_hardware
  const hal::SimHal* truth_ = nullptr;
  FrameObserver* probe_observer_ = nullptr;
  std::unique_ptr<StancePredictor> stance_predictor_;  // built at the first probe
  std::vector<OffsetHypothesis> probe_nearest_;  // the last probe's nearest hypotheses, if it found none
  std::uint64_t probe_falls_seen_ = 0;    // the gait falls the last probe decision saw (falls_)
  int probes_this_condition_ = 0;
  std::uint64_t deployed_falls_ = 0;    // the gait falls (falls_) when the running genome was deployed
  int fall_sessions_this_condition_ = 0;
  std::uint64_t offsets_refuted_until_ = 0;  // frame: offset diagnoses up to it are dismissed (the probe)
  std::vector<models::Fault> calibrated_;  // the calibration errors corrected (their fault_events rows open)
  std::vector<Diagnosis> suspected_offsets_;  // on_detector_events -> probe_suspected_offsets
  BoundedCache<TiltProfile> tilt_profiles_{256};  // genome hash | body -> its gait's

  std::mutex requests_mutex_;  // requests_: work other threads hand to the supervisor thread
  std::deque<std::function<void()>> requests_;
  std::atomic<bool> running_thread_{false};

  std::atomic<bool> stop_{false};
  std::atomic<bool> forget_requested_{false};  // clear_injected: drop every diagnosis
  std::thread thread_;
};

}  // namespace regait::daemon
