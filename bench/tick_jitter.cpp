// Control-loop tick jitter (issue 5, "Benchmarks"; figures in docs/performance.md).
//
// Runs the daemon's real ControlLoop (its thread, absolute-time clock_nanosleep,
// SCHED_FIFO when permitted) at 125 Hz in real time on the SimHal with the fault
// detector observing every frame and a genome deployed, while a recovery child
// (`regait evolve --threads 2`, nice 19, as the supervisor spawns it) keeps both cores
// busy. The SimHal is wrapped in a backend that stamps CLOCK_MONOTONIC at each read()
// (the start of a tick's work, right after the wake-up) and write() (its end), into
// arrays allocated before the loop starts, so the measurement adds two clock reads to
// the tick and nothing else.
//
// Prints: period error (interval between consecutive tick starts minus the period)
// p50/p99/p99.9/max as absolute values, µs; the lateness of each tick start against
// the loop's absolute schedule; tick duration (read to end of write) p50/p99/p99.9/max;
// deadline misses (the loop's own counter); realtime status; the machine's load average.
//
//   tick_jitter [--minutes M] [--genome FILE] [--regait BIN] [--child-threads N]
//               [--no-child] [--no-realtime] [--rate HZ]
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "cli/cli_args.hpp"
#include "daemon/child_process.hpp"
#include "daemon/control_loop.hpp"
#include "daemon/detector.hpp"
#include "evolution/genome.hpp"
#include "hal/sim_hal.hpp"
#include "models/robot_model.hpp"
#include "sim/run_config.hpp"

namespace {

using namespace regait;

std::int64_t now_ns() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

// A SimHal that stamps the clock at each read and write (preallocated, no allocation).
class TimedBackend final : public hal::Backend {
 public:
  TimedBackend(std::unique_ptr<hal::SimHal> sim, std::size_t capacity)
      : sim_(std::move(sim)), reads_(capacity), writes_(capacity) {}
  std::string name() const override { return "timed-sim"; }
  bool on_configure() override { return sim_->on_configure(); }
  bool on_activate() override { return sim_->on_activate(); }
  bool on_deactivate() override { return sim_->on_deactivate(); }
  bool on_error() override { return sim_->on_error(); }
  hal::Status read(hal::Frame& frame) noexcept override {
    const std::int64_t t = now_ns();
    if (recording_ && n_reads_ < reads_.size()) reads_[n_reads_++] = t;
    return sim_->read(frame);
  }
  hal::Status write(const hal::Command& command) noexcept override {
    const hal::Status s = sim_->write(command);
    if (recording_ && n_writes_ < writes_.size() && n_writes_ + 1 == n_reads_) writes_[n_writes_++] = now_ns();
    return s;
  }
  void record(bool on) noexcept { recording_.store(on); }
  std::size_t count() const noexcept { return std::min(n_reads_, n_writes_); }
  const std::vector<std::int64_t>& reads() const { return reads_; }
  const std::vector<std::int64_t>& writes() const { return writes_; }
  hal::SimHal& sim() { return *sim_; }

 private:
  std::unique_ptr<hal::SimHal> sim_;
  std::vector<std::int64_t> reads_, writes_;
  std::size_t n_reads_ = 0, n_writes_ = 0;
  std::atomic<bool> recording_{false};
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(std::clamp(q * (v.size() - 1), 0.0, double(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

void print_row(const char* name, const std::vector<double>& v) {
  std::printf("%-34s %9.1f %9.1f %9.1f %9.1f %9.1f\n", name, quantile(v, 0.5), quantile(v, 0.99),
              quantile(v, 0.999), v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()),
              v.empty() ? 0.0 : [&] {
                double s = 0;
                for (double x : v) s += x;
                return s / v.size();
              }());
}

}  // namespace

int main(int argc, char** argv) try {
  cli::ArgParser args("tick_jitter",
                      "Control-loop tick jitter at 125 Hz on the SimHal in real time, with a recovery\n"
                      "child (regait evolve --threads 2, nice 19) evolving beside it.");
  args.positional("", "", 0, 0)
      .option("minutes", "M", "wall minutes to measure (default 10)")
      .option("genome", "FILE", "genome the loop runs (default models/genomes/start.genome)")
      .option("regait", "BIN", "the regait binary for the child (default: build/regait next to this)")
      .option("child-threads", "N", "the child's --threads (default 2)")
      .option("rate", "HZ", "control rate (default 125)")
      .flag("no-child", "no evolution child (the idle baseline)")
      .flag("no-realtime", "do not try SCHED_FIFO");
  if (!args.parse(argc - 1, argv + 1)) return 0;
  const double minutes = args.get_double("minutes", 10, 0.01, 1e4);
  const double rate = args.get_double("rate", 125, 1, 10000);
  const std::string genome_path = args.get_or("genome", REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  const auto self = std::filesystem::read_symlink("/proc/self/exe");
  const std::string regait_bin =
      args.get_or("regait", (self.parent_path().parent_path() / "daemon" / "regait").string());
  const long long child_threads = args.get_int("child-threads", 2, 1, 64);

  const auto model = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  const sim::EvaluationConfig evaluation = sim::load_run_config("default").evaluation;
  const auto ticks_expected = static_cast<std::size_t>(minutes * 60 * rate);
  auto timed = std::make_unique<TimedBackend>(std::make_unique<hal::SimHal>(model), ticks_expected + 4096);
  TimedBackend* backend = timed.get();
  hal::HardwareComponent hardware(std::move(timed));
  daemon::Detector detector(model);
  daemon::LoopConfig config;
  config.rate_hz = rate;
  config.time_scale = 1;
  config.realtime = !args.has("no-realtime");
  daemon::ControlLoop loop(hardware, &detector, config, sim::start_pose(*model));
  loop.deploy(std::make_shared<const daemon::DeployedController>(evolution::load_genome_file(genome_path), evaluation,
                                                                 sim::joint_layout(*model)));

  std::unique_ptr<daemon::ChildProcess> child;
  const bool child_ran = !args.has("no-child");
  const auto work = std::filesystem::temp_directory_path() / ("tick_jitter." + std::to_string(::getpid()));
  if (!args.has("no-child")) {
    std::filesystem::create_directories(work);
    child = std::make_unique<daemon::ChildProcess>(
        std::vector<std::string>{regait_bin, "evolve", "--threads", std::to_string(child_threads), "--minutes",
                                 std::to_string(minutes + 1), "--no-archive", "--out", (work / "run").string(),
                                 "--seed", "1"},
        19);
    // let it build its population and load both cores before measuring
    std::vector<std::string> out, err;
    for (int i = 0; i < 30; ++i) child->poll(100, out, err);
  }
  const std::string load_before = load_average();
  loop.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // settle, then measure
  const daemon::LoopStatus before = loop.status();
  backend->record(true);
  const auto started = std::chrono::steady_clock::now();
  std::vector<std::string> out, err;
  while (std::chrono::steady_clock::now() - started < std::chrono::duration<double>(minutes * 60)) {
    if (child) {
      child->poll(200, out, err);
      out.clear();
      err.clear();
      if (child->exited()) {
        std::cerr << "tick_jitter: the evolution child ended early: " << daemon::describe_wait_status(*child->exited())
                  << "\n";
        child.reset();
      }
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  backend->record(false);
  const std::string load_after = load_average();
  const daemon::LoopStatus after = loop.status();
  if (child) child->stop(2000);
  loop.stop();
  std::error_code ec;
  std::filesystem::remove_all(work, ec);

  const std::size_t n = backend->count();
  const auto& r = backend->reads();
  const auto& w = backend->writes();
  const double period_ns = 1e9 / rate;
  std::vector<double> period_error, lateness, duration;
  period_error.reserve(n);
  lateness.reserve(n);
  duration.reserve(n);
  // The loop's schedule is next += period from its first tick; after a miss it restarts
  // from the late tick's end. Lateness is measured against a grid re-anchored the same way
  // (at the earliest start seen since the last miss), so it is the wake-up latency.
  std::int64_t anchor = n ? r[0] : 0;
  std::size_t anchor_k = 0;
  for (std::size_t k = 0; k < n; ++k) {
    duration.push_back((w[k] - r[k]) / 1e3);
    if (k > 0) period_error.push_back(std::abs((r[k] - r[k - 1]) - period_ns) / 1e3);
    double ideal = anchor + (k - anchor_k) * period_ns;
    if (k > 0 && w[k - 1] > ideal) {  // a miss: the loop restarts its schedule from now
      anchor = r[k];
      anchor_k = k;
      ideal = anchor;
    }
    double late = (r[k] - ideal) / 1e3;
    if (late < 0) {  // an earlier wake than the grid: the grid was anchored late
      anchor = r[k];
      anchor_k = k;
      late = 0;
    }
    lateness.push_back(late);
  }
  std::printf("tick_jitter: %.1f min at %.0f Hz, %zu ticks measured, child %s (threads %lld, nice 19)\n", minutes,
              rate, n, child_ran ? "evolving" : "none", child_threads);
  std::printf("realtime: %s%s%s\n", after.realtime ? "SCHED_FIFO" : "no",
              after.realtime_note.empty() ? "" : " - ", after.realtime_note.c_str());
  std::printf("load average before: %s  after: %s  (cores: %u)\n", load_before.c_str(), load_after.c_str(),
              std::thread::hardware_concurrency());
  std::printf("%-34s %9s %9s %9s %9s %9s\n", "us", "p50", "p99", "p99.9", "max", "mean");
  print_row("period error |dt - period|", period_error);
  print_row("start lateness vs schedule", lateness);
  print_row("tick duration (read..write)", duration);
  std::printf("deadline misses: %llu of %llu ticks (loop counter, over the measurement)\n",
              static_cast<unsigned long long>(after.deadline_misses - before.deadline_misses),
              static_cast<unsigned long long>(after.ticks - before.ticks));
  std::size_t over_period = 0;
  for (double d : duration) over_period += d * 1e3 > period_ns;
  std::printf("ticks longer than the period: %zu; loop max tick %.0f us; detector judgements %llu\n", over_period,
              after.max_tick_us, static_cast<unsigned long long>(detector.judgements()));
  return 0;
} catch (const std::exception& e) {
  std::cerr << "tick_jitter: " << e.what() << "\n";
  return 1;
}
