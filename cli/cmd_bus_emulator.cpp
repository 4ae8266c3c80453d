// regait bus-emulator: the simulated robot behind a pseudo-terminal, answering Dynamixel
// Protocol 2.0 as 12 XL430-W250s (hal/dynamixel/emulator.hpp, docs/hardware.md).
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "hal/dynamixel/emulator.hpp"
#include "hal/dynamixel/xl430.hpp"
#include "models/faults.hpp"

namespace regait::cli {

namespace {

using Clock = std::chrono::steady_clock;

// "1,2,3,...": exactly 12 numbers.
template <typename T>
std::array<T, hal::kJointCount> twelve(const std::string& option, const std::string& text) {
  std::array<T, hal::kJointCount> out{};
  std::stringstream in(text);
  std::string item;
  int n = 0;
  while (std::getline(in, item, ',')) {
    if (n >= hal::kJointCount) throw UsageError("--" + option + ": more than 12 values");
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size()) throw std::invalid_argument(item);
      out[n++] = static_cast<T>(v);
    } catch (const std::exception&) {
      throw UsageError("--" + option + ": '" + item + "' is not a number");
    }
  }
  if (n != hal::kJointCount) throw UsageError("--" + option + ": expected 12 comma-separated values, got " + std::to_string(n));
  return out;
}

// The control FIFO: one command per line (Emulator::command), each logged with its result.
class ControlFifo {
 public:
  ControlFifo(std::string path, hal::dynamixel::Emulator& emulator) : path_(std::move(path)), emulator_(emulator) {
    struct stat st{};
    if (::stat(path_.c_str(), &st) == 0) {
      if (!S_ISFIFO(st.st_mode)) throw std::runtime_error(path_ + " exists and is not a FIFO");
    } else if (::mkfifo(path_.c_str(), 0600) != 0) {
      throw std::runtime_error("mkfifo " + path_ + ": " + std::strerror(errno));
    }
    read_fd_ = ::open(path_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    keep_fd_ = ::open(path_.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);  // no EOF between writers
    if (read_fd_ < 0) throw std::runtime_error("open " + path_ + ": " + std::strerror(errno));
    thread_ = std::thread([this] { run(); });
  }
  ~ControlFifo() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (read_fd_ >= 0) ::close(read_fd_);
    if (keep_fd_ >= 0) ::close(keep_fd_);
    ::unlink(path_.c_str());
  }

 private:
  void run() {
    std::string pending;
    char buffer[512];
    while (!stop_) {
      pollfd p{read_fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::read(read_fd_, buffer, sizeof buffer);
      if (n <= 0) continue;
      pending.append(buffer, static_cast<std::size_t>(n));
      for (auto nl = pending.find('\n'); nl != std::string::npos; nl = pending.find('\n')) {
        const std::string line = pending.substr(0, nl);
        pending.erase(0, nl + 1);
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        try {
          log::info("emulator.command", {{"line", line}, {"result", emulator_.command(line)}});
        } catch (const std::exception& e) {
          log::warn("emulator.command_refused", {{"line", line}, {"error", e.what()}});
        }
      }
    }
  }
  std::string path_;
  hal::dynamixel::Emulator& emulator_;
  int read_fd_ = -1, keep_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

std::string summary_errors(const hal::dynamixel::EmulatorTruth& t, const models::RobotModel& model) {
  std::string out;
  for (int j = 0; j < hal::kJointCount; ++j) {
    const auto& s = t.servos[j];
    if (!s.hardware_error && !s.silent && !s.watchdog_tripped) continue;
    if (!out.empty()) out += ";";
    char b[16];
    std::snprintf(b, sizeof b, "0x%02X", s.hardware_error);
    out += model.joints[j].name + ":" + b;
    if (s.silent) out += ",silent";
    if (s.watchdog_tripped) out += ",watchdog";
  }
  return out.empty() ? "-" : out;
}

}  // namespace

int cmd_bus_emulator(int argc, char** argv) {
  ArgParser args("bus-emulator",
                 "Puts the simulated robot behind a serial line: opens a pseudo-terminal pair, links\n"
                 "its slave at --link and answers Dynamixel Protocol 2.0 on it as 12 XL430-W250\n"
                 "servos whose shafts are the joints of the ODE robot, stepped in real time from the\n"
                 "goal positions it receives (docs/hardware.md). Faults on command: write lines such\n"
                 "as 'drop 0.2 knee_l', 'corrupt 0.1', 'silence knee_l', 'answer knee_l', 'overload\n"
                 "knee_l', 'fault knee_l:locked', 'clear all', 'bus-ok' to the control FIFO. Ground\n"
                 "truth on stderr every --summary-interval seconds (event=emulator.summary ...\n"
                 "walked_m=X). SIGTERM or SIGINT stop it and remove the link.");
  args.positional("", "", 0, 0)
      .option("link", "PATH", "where to link the pseudo-terminal's slave (required), e.g. /tmp/regait-bus")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("ids", "LIST", "the 12 servo ids in the model's joint order (default 1,2,...,12)")
      .option("faults", "SPEC", "body faults from the start (canonical string or file, docs/faults.md)")
      .option("control", "FIFO", "the command FIFO (default: PATH.ctl; '-': none)")
      .option("directions", "LIST", "how each servo is mounted, 12 of +1/-1 (default all +1)")
      .option("offsets-units", "LIST", "each horn's misalignment, 12 values in servo units (default 0)")
      .option("return-delay-us", "N", "Return Delay Time at power on, µs (default 500, the factory's)")
      .option("baud", "N", "the servos' baud rate, bit/s (default 1000000)")
      .option("boot-s", "S", "seconds a servo is off the bus after a Reboot (default 0.1)")
      .option("stand-up-after", "S", "stand a fallen robot up after S seconds (default 2; 0: never)")
      .option("summary-interval", "S", "seconds between summary lines (default 5)")
      .option("run-for", "S", "stop after S seconds (default: until SIGTERM/SIGINT)")
      .option("realtime-priority", "N", "SCHED_FIFO priority of the bus and physics threads (default 50; 0: none)")
      .option("seed", "N", "seed of the dropped and corrupt replies (default 1)")
      .flag("no-pacing", "answer at once instead of at the wire's speed")
      .flag("start-free", "start the physics at once (default: the robot is held until every servo has torque)");
  if (!args.parse(argc, argv)) return 0;
  if (!args.has("link")) throw UsageError("--link PATH is required");

  hal::dynamixel::EmulatorOptions options;
  options.link = *args.get("link");
  if (args.has("ids")) options.ids = twelve<int>("ids", *args.get("ids"));
  if (args.has("directions")) options.directions = twelve<int>("directions", *args.get("directions"));
  if (args.has("offsets-units")) options.offsets_units = twelve<double>("offsets-units", *args.get("offsets-units"));
  options.return_delay_register = static_cast<int>(args.get_int("return-delay-us", 500, 0, 508) / 2);
  const long baud = static_cast<long>(args.get_int("baud", 1000000, 9600, 4500000));
  options.baud_register = -1;
  for (int r = 0; r <= 7; ++r)
    if (hal::dynamixel::xl430::baud_of_register(r) == baud) options.baud_register = r;
  if (options.baud_register < 0) throw UsageError("--baud: the XL430 has 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000");
  options.boot_s = args.get_double("boot-s", 0.1, 0, 10);
  options.sim.reset_after_fall_s = args.get_double("stand-up-after", 2, 0, 3600);
  options.pace = !args.has("no-pacing");
  options.hold_until_torque = !args.has("start-free");
  options.realtime_priority = static_cast<int>(args.get_int("realtime-priority", 50, 0, 99));
  options.seed = static_cast<std::uint32_t>(args.get_int("seed", 1, 0, 1LL << 31));
  const double summary_interval = args.get_double("summary-interval", 5, 0.1, 86400);
  const double run_for = args.get_double("run-for", 0, 0, 1e9);
  const auto model = load_model_or_default(args.get_or("model", ""));
  if (args.has("faults")) options.faults = load_fault_spec(*args.get("faults"));
  const std::string control = args.get_or("control", options.link + ".ctl");

  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  hal::dynamixel::Emulator emulator(model, options);
  emulator.start();
  std::unique_ptr<ControlFifo> fifo;
  if (control != "-") fifo = std::make_unique<ControlFifo>(control, emulator);
  std::string ids;
  for (int id : options.ids) ids += (ids.empty() ? "" : ",") + std::to_string(id);
  log::info("emulator.start", {{"link", options.link}, {"pty", emulator.slave_path()}, {"control", control},
                               {"model", model->name}, {"ids", ids}, {"baud", std::to_string(baud)},
                               {"pacing", options.pace ? "wire" : "none"},
                               {"faults", options.faults.empty() ? "-" : options.faults.to_string()}});

  const auto started = Clock::now();
  auto last_summary = started;
  const auto summary = [&](const char* event) {
    const auto t = emulator.truth();
    int torque = 0;
    for (const auto& s : t.servos) torque += s.torque;
    log::info(event, {{"uptime_s", fixed(std::chrono::duration<double>(Clock::now() - started).count(), 1)},
                      {"body", t.body_started ? "walking" : "held"},
                      {"ticks", std::to_string(t.physics_ticks)}, {"late_ticks", std::to_string(t.late_ticks)},
                      {"lost_ticks", std::to_string(t.lost_ticks)},
                      {"walked_m", fixed(t.body.forward_m, 3)}, {"falls", std::to_string(t.body.falls)},
                      {"torque_on", std::to_string(torque)}, {"packets", std::to_string(t.packets)},
                      {"replies", std::to_string(t.replies)}, {"dropped", std::to_string(t.dropped)},
                      {"corrupted", std::to_string(t.corrupted)}, {"bad_packets", std::to_string(t.bad_packets)},
                      {"servo_errors", summary_errors(t, *model)},
                      {"body_faults", t.body.injected.empty() ? "-" : t.body.injected.to_string()}});
  };
  int stop_signal = 0;
  while (true) {
    const timespec wait{0, 100'000'000};
    const int sig = sigtimedwait(&stop_signals, nullptr, &wait);
    if (sig == SIGTERM || sig == SIGINT) {
      stop_signal = sig;
      break;
    }
    const double wall_s = std::chrono::duration<double>(Clock::now() - started).count();
    if (run_for > 0 && wall_s >= run_for) break;
    if (std::chrono::duration<double>(Clock::now() - last_summary).count() >= summary_interval) {
      last_summary = Clock::now();
      summary("emulator.summary");
    }
  }
  fifo.reset();
  summary("emulator.summary");
  emulator.stop();
  log::info("emulator.stop", {{"signal", stop_signal ? strsignal(stop_signal) : "run-for"}});
  return 0;
}

}  // namespace regait::cli
