#include "daemon/evolution_child.hpp"

#include <poll.h>
#include <sys/wait.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "base/log.hpp"
#include "sim/run_config.hpp"

namespace regait::daemon {

namespace {

using json = nlohmann::json;

using log::fixed;

// A child that cannot be started is tried again after this.
constexpr auto kStartRetry = std::chrono::seconds(5);

}  // namespace

EvolutionChild::EvolutionChild(EvolutionChildSettings settings, EvolutionTask task, Report& report)
    : settings_(std::move(settings)), task_(std::move(task)), started_(Clock::now()) {
  start(report);
}

EvolutionChild::~EvolutionChild() { stop(0); }

std::optional<pid_t> EvolutionChild::pid() const noexcept {
  if (!process_) return std::nullopt;
  return process_->pid();
}

void EvolutionChild::start(Report& report) {
  const double elapsed_min = std::chrono::duration<double>(Clock::now() - started_).count() / 60.0;
  const double minutes = settings_.budget_minutes - elapsed_min;
  if (minutes <= 0.05 / 60) {
    state_ = State::finished;
    return;
  }
  attempt_dir_ = task_.dir + "-" + std::to_string(attempt_);
  std::filesystem::create_directories(attempt_dir_);
  std::vector<std::string> seeds, hashes;
  for (const evolution::Genome& g : task_.seeds ? task_.seeds() : std::vector<evolution::Genome>{}) {
    const std::string h = evolution::content_hash(g);
    if (std::find(hashes.begin(), hashes.end(), h) != hashes.end()) continue;
    hashes.push_back(h);
    const std::string path = attempt_dir_ + "/seed-" + h.substr(0, 12) + ".genome";
    evolution::save_genome_file(g, path);
    seeds.push_back(path);
  }
  sim::RunConfig rc = sim::run_preset("default");
  rc.evaluation = task_.evaluation;
  if (settings_.population > 0) rc.evolution.population_size = settings_.population;
  rc.evolution.seed_variants = settings_.seed_variants;
  const std::string config_path = attempt_dir_ + "/config.json";
  std::ofstream(config_path) << sim::to_json(rc).dump(2) << "\n";
  std::string seed_list;
  for (const auto& s : seeds) seed_list += (seed_list.empty() ? "" : ",") + s;
  std::vector<std::string> argv = {settings_.regait_binary, "evolve", "--json-events",
                                   "--config", config_path,
                                   "--faults", task_.condition.to_string(),
                                   "--seed", std::to_string(settings_.seed + static_cast<std::uint64_t>(attempt_)),
                                   "--minutes", fixed(minutes, 4),
                                   "--threads", std::to_string(settings_.threads),
                                   "--out", attempt_dir_,
                                   "--archive", task_.archive_path};
  if (!seed_list.empty()) argv.insert(argv.end(), {"--seed-genomes", seed_list});
  try {
    process_ = std::make_unique<ChildProcess>(argv, settings_.nice);
  } catch (const std::exception& e) {
    log::error("recovery.child_failed_to_start", {{"what", e.what()}});
    state_ = State::waiting_to_restart;
    restart_at_ = Clock::now() + kStartRetry;
    return;
  }
  state_ = State::running;
  last_output_ = Clock::now();
  ++report.starts;
  if (attempt_ > 0) ++report.restarts;
  log::info(attempt_ > 0 ? "recovery.child_restarted" : "recovery.child_started",
            {{"pid", std::to_string(process_->pid())}, {"attempt", std::to_string(attempt_)},
             {"minutes", fixed(minutes, 2)}, {"seeds", std::to_string(seeds.size())}, {"out", attempt_dir_}});
}

void EvolutionChild::handle_line(const std::string& line, Report& report) {
  json event;
  try {
    event = json::parse(line);
  } catch (const json::exception&) {
    log::debug("recovery.child_stdout", {{"line", line}});
    return;
  }
  const std::string type = event.is_object() ? event.value("event", "") : "";
  if (type == "best") {
    // best.genome may already hold a newer best: that one is weighed now, and again (the
    // supervisor's cache) when its own line comes
    evolution::Genome genome;
    try {
      genome = evolution::load_genome_file(attempt_dir_ + "/best.genome");
    } catch (const std::exception& e) {
      log::warn("recovery.unreadable_best", {{"what", e.what()}});
      return;
    }
    const double reported =
        event.contains("outcome") && event["outcome"].is_object() ? event["outcome"].value("fitness", 0.0) : 0.0;
    log::info("recovery.improvement",
              {{"genome", event.value("genome", std::string()).substr(0, 12)}, {"reported_fitness", fixed(reported, 3)}});
    report.improvements.push_back(std::move(genome));
  } else if (type == "finished") {
    log::info("recovery.child_finished", {{"summary", event.value("summary", json::object()).dump()}});
  }
}

void EvolutionChild::poll(int timeout_ms, int wake_fd, Report& report) {
  if (state_ == State::waiting_to_restart) {
    if (Clock::now() >= restart_at_) {
      start(report);
    } else if (wake_fd >= 0) {
      pollfd p{wake_fd, POLLIN, 0};
      ::poll(&p, 1, timeout_ms);
    }
    return;
  }
  if (state_ != State::running || !process_) return;
  std::vector<std::string> out, err;
  process_->poll(timeout_ms, out, err, wake_fd);
  if (!out.empty() || !err.empty()) last_output_ = Clock::now();
  for (const auto& line : out) handle_line(line, report);
  for (const auto& line : err) log::debug("recovery.child_stderr", {{"line", line}});
  std::optional<int> status = process_->exited();
  bool hung = false;
  if (!status && std::chrono::duration<double>(Clock::now() - last_output_).count() > settings_.hang_timeout_s) {
    log::warn("recovery.child_hung",
              {{"pid", std::to_string(process_->pid())}, {"silent_s", fixed(settings_.hang_timeout_s, 0)}});
    process_->kill_now();
    status = process_->exited();
    hung = true;
  }
  if (!status) return;
  out.clear();
  process_->poll(0, out, err);  // the rest of its output
  for (const auto& line : out) handle_line(line, report);
  ended(*status, hung, report);
}

void EvolutionChild::ended(int wait_status, bool hung, Report& report) {
  const bool failed = hung || !WIFEXITED(wait_status) || WEXITSTATUS(wait_status) != 0;
  const pid_t pid = process_->pid();
  process_.reset();
  if (!failed) {
    log::info("recovery.child_done", {{"pid", std::to_string(pid)}});
    state_ = State::finished;
    return;
  }
  ++report.failures;
  if (attempt_ >= settings_.max_restarts) {
    log::error("recovery.child_gave_up", {{"pid", std::to_string(pid)}, {"how", describe_wait_status(wait_status)},
                                          {"restarts", std::to_string(attempt_)}});
    state_ = State::crashed;
    return;
  }
  const double backoff = std::min(60.0, settings_.restart_backoff_s * (1 << std::min(attempt_, 6)));
  ++attempt_;
  state_ = State::waiting_to_restart;
  restart_at_ = Clock::now() + std::chrono::milliseconds(static_cast<int>(backoff * 1000));
  log::warn("recovery.child_failed", {{"pid", std::to_string(pid)}, {"how", describe_wait_status(wait_status)},
                                      {"restart_in_s", fixed(backoff, 1)}});
}

void EvolutionChild::stop(int grace_ms) {
  if (process_) {
    const int status = process_->stop(grace_ms);
    log::info("recovery.child_stopped", {{"pid", std::to_string(process_->pid())}, {"how", describe_wait_status(status)}});
    process_.reset();
  }
  if (!done()) state_ = State::finished;
}

}  // namespace regait::daemon
