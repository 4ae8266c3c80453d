#include "hal/dynamixel/emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "base/log.hpp"
#include "hal/dynamixel/protocol.hpp"
#include "hal/dynamixel/xl430.hpp"
#include "models/faults.hpp"

namespace regait::hal::dynamixel {

namespace {

using namespace xl430;

std::int64_t now_ns() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

void sleep_until(std::int64_t ns) noexcept {
  const timespec wake{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
  }
}

// One item of the control table: where, how wide, who may write it, its range.
struct Item {
  std::uint16_t address;
  std::uint8_t size;
  bool writable;
  bool eeprom;          // writable only with torque off (EEPROM, and the indirect addresses)
  std::int64_t lo, hi;  // allowed values (signed items as signed)
  bool is_signed;
};

constexpr Item kItems[] = {
    {kAddrModelNumber, 2, false, true, 0, 0, false},
    {kAddrModelInformation, 4, false, true, 0, 0, false},
    {kAddrFirmwareVersion, 1, false, true, 0, 0, false},
    {kAddrId, 1, true, true, 0, 252, false},
    {kAddrBaudRate, 1, true, true, 0, 7, false},
    {kAddrReturnDelay, 1, true, true, 0, 254, false},
    {kAddrDriveMode, 1, true, true, 0, 13, false},
    {kAddrOperatingMode, 1, true, true, 0, 16, false},
    {kAddrShadowId, 1, true, true, 0, 255, false},
    {kAddrProtocolType, 1, true, true, 1, 2, false},
    {kAddrHomingOffset, 4, true, true, -1044479, 1044479, true},
    {kAddrMovingThreshold, 4, true, true, 0, 1023, false},
    {kAddrTemperatureLimit, 1, true, true, 0, 100, false},
    {kAddrMaxVoltage, 2, true, true, 60, 140, false},
    {kAddrMinVoltage, 2, true, true, 60, 140, false},
    {kAddrPwmLimit, 2, true, true, 0, 885, false},
    {kAddrVelocityLimit, 4, true, true, 0, 1023, false},
    {kAddrMaxPosition, 4, true, true, 0, 4095, false},
    {kAddrMinPosition, 4, true, true, 0, 4095, false},
    {kAddrStartupConfig, 1, true, true, 0, 3, false},
    {kAddrShutdown, 1, true, true, 0, 255, false},
    {kAddrTorqueEnable, 1, true, false, 0, 1, false},
    {kAddrLed, 1, true, false, 0, 1, false},
    {kAddrStatusReturnLevel, 1, true, false, 0, 2, false},
    {kAddrRegisteredInstruction, 1, false, false, 0, 1, false},
    {kAddrHardwareErrorStatus, 1, false, false, 0, 255, false},
    {kAddrVelocityIGain, 2, true, false, 0, 16383, false},
    {kAddrVelocityPGain, 2, true, false, 0, 16383, false},
    {kAddrPositionDGain, 2, true, false, 0, 16383, false},
    {kAddrPositionIGain, 2, true, false, 0, 16383, false},
    {kAddrPositionPGain, 2, true, false, 0, 16383, false},
    {kAddrFeedforward2, 2, true, false, 0, 16383, false},
    {kAddrFeedforward1, 2, true, false, 0, 16383, false},
    {kAddrBusWatchdog, 1, true, false, 0, 127, false},
    {kAddrGoalPwm, 2, true, false, -885, 885, true},
    {kAddrGoalVelocity, 4, true, false, -1023, 1023, true},
    {kAddrProfileAcceleration, 4, true, false, 0, 32767, false},
    {kAddrProfileVelocity, 4, true, false, 0, 32767, false},
    {kAddrGoalPosition, 4, true, false, 0, 4095, false},
    {kAddrRealtimeTick, 2, false, false, 0, 0, false},
    {kAddrMoving, 1, false, false, 0, 0, false},
    {kAddrMovingStatus, 1, false, false, 0, 0, false},
    {kAddrPresentPwm, 2, false, false, 0, 0, true},
    {kAddrPresentLoad, 2, false, false, 0, 0, true},
    {kAddrPresentVelocity, 4, false, false, 0, 0, true},
    {kAddrPresentPosition, 4, false, false, 0, 0, false},
    {kAddrVelocityTrajectory, 4, false, false, 0, 0, true},
    {kAddrPositionTrajectory, 4, false, false, 0, 0, false},
    {kAddrPresentInputVoltage, 2, false, false, 0, 0, false},
    {kAddrPresentTemperature, 1, false, false, 0, 0, false},
    {kAddrBackupReady, 1, false, false, 0, 0, false},
};

const Item* item_at(std::size_t address) noexcept {
  for (const Item& i : kItems)
    if (i.address == address) return &i;
  // the indirect block: 28 two-byte addresses, then 28 one-byte data
  static const std::array<Item, 2 * kIndirectCount> indirect = [] {
    std::array<Item, 2 * kIndirectCount> items{};
    for (int k = 0; k < kIndirectCount; ++k) {
      items[k] = {static_cast<std::uint16_t>(kAddrIndirectAddress1 + 2 * k), 2, true, true, 64, 661, false};
      items[kIndirectCount + k] = {static_cast<std::uint16_t>(kAddrIndirectData1 + k), 1, true, false, 0, 255, false};
    }
    return items;
  }();
  for (const Item& i : indirect)
    if (i.address == address) return &i;
  return nullptr;
}

bool is_indirect_data(std::size_t address) noexcept {
  return address >= kAddrIndirectData1 && address < kAddrIndirectData1 + kIndirectCount;
}

long bits_per_second(speed_t speed) noexcept {
  switch (speed) {
    case B9600: return 9600;
    case B57600: return 57600;
    case B115200: return 115200;
    case B1000000: return 1000000;
    case B2000000: return 2000000;
    case B3000000: return 3000000;
    case B4000000: return 4000000;
    default: return 0;
  }
}

speed_t speed_of(long bps) noexcept {
  switch (bps) {
    case 9600: return B9600;
    case 57600: return B57600;
    case 115200: return B115200;
    case 2000000: return B2000000;
    case 3000000: return B3000000;
    case 4000000: return B4000000;
    default: return B1000000;
  }
}

void set_realtime(int priority, const char* who) {
  if (priority <= 0) return;
  sched_param param{};
  param.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (rc != 0)
    log::warn("emulator.realtime", {{"thread", who}, {"realtime", "false"}, {"reason", std::strerror(rc)}});
}

constexpr double kTwoPi = 2 * std::numbers::pi;

}  // namespace

// ---- one servo's state ------------------------------------------------------------------

struct Emulator::Servo {
  int joint = 0;
  std::array<std::uint8_t, kTableSize> table{};
  std::uint8_t forced_errors = 0;  // latched by command until reboot
  bool silent = false;             // disconnected: hears nothing, says nothing
  double drop = 0, corrupt = 0;
  std::int64_t booting_until = 0;
  std::int64_t last_packet_ns = 0;
  bool registered = false;  // Reg Write pending
  std::uint16_t registered_address = 0;
  std::vector<std::uint8_t> registered_data;
  double last_present_ticks = 0;
  std::uint64_t reboots = 0;

  std::uint8_t id() const noexcept { return table[kAddrId]; }
  std::uint32_t get(std::size_t address, int size) const noexcept {
    std::uint32_t v = 0;
    for (int k = 0; k < size; ++k) v |= static_cast<std::uint32_t>(table[address + k]) << (8 * k);
    return v;
  }
  void set(std::size_t address, int size, std::uint32_t value) noexcept {
    for (int k = 0; k < size; ++k) table[address + k] = static_cast<std::uint8_t>((value >> (8 * k)) & 0xFF);
  }
  bool torque() const noexcept { return table[kAddrTorqueEnable] != 0; }
  bool watchdog_tripped() const noexcept { return table[kAddrBusWatchdog] == 0xFF; }
  std::uint8_t shutdown_bits() const noexcept { return table[kAddrHardwareErrorStatus] & table[kAddrShutdown]; }
  void reset_ram(std::uint32_t present) noexcept {
    for (std::size_t a = kAddrTorqueEnable; a < kTableSize; ++a) table[a] = 0;
    for (int k = 0; k < kIndirectCount; ++k) set(kAddrIndirectAddress1 + 2 * k, 2, kAddrIndirectData1 + k);
    table[kAddrStatusReturnLevel] = 2;
    set(kAddrVelocityIGain, 2, 1000);
    set(kAddrVelocityPGain, 2, 100);
    set(kAddrPositionDGain, 2, 4000);
    set(kAddrPositionPGain, 2, 640);
    set(kAddrGoalPosition, 4, present);
    set(kAddrPresentPosition, 4, present);
    set(kAddrPositionTrajectory, 4, present);
    registered = false;
  }
  // The address Indirect Data `address` stands for (itself for any other address).
  std::size_t target(std::size_t address) const noexcept {
    if (!is_indirect_data(address)) return address;
    return get(kAddrIndirectAddress1 + 2 * (address - kAddrIndirectData1), 2);
  }
  // Reads [address, address + length) into out: gaps between items read 0, Indirect Data
  // the bytes their Indirect Addresses name (0 beyond our table).
  StatusError read(std::size_t address, std::size_t length, std::uint8_t* out) const noexcept {
    if (length == 0) return StatusError::data_length_error;
    if (address + length > kTableSize) return StatusError::access_error;
    for (std::size_t k = 0; k < length; ++k) {
      const std::size_t t = target(address + k);
      out[k] = t < kTableSize ? table[t] : 0;
    }
    return StatusError::none;
  }
  // Validates every item written first, then writes them all (or none).
  StatusError write(std::size_t address, const std::uint8_t* data, std::size_t length) noexcept {
    if (length == 0) return StatusError::data_length_error;
    for (int pass = 0; pass < 2; ++pass) {
      std::size_t at = address;
      while (at < address + length) {
        const Item* item = item_at(at);
        if (!item) return StatusError::access_error;  // a gap, or the middle of an item
        if (at + item->size > address + length) return StatusError::data_length_error;
        if (!item->writable) return StatusError::access_error;
        if (item->eeprom && torque()) return StatusError::access_error;  // EEPROM locked
        std::uint32_t raw = 0;
        for (int k = 0; k < item->size; ++k) raw |= static_cast<std::uint32_t>(data[at - address + k]) << (8 * k);
        std::int64_t value = raw;
        if (item->is_signed) {
          if (item->size == 2) value = static_cast<std::int16_t>(raw);
          if (item->size == 4) value = static_cast<std::int32_t>(raw);
        }
        if (is_indirect_data(at)) {
          // a byte of the item its address names, with that item's access rules
          const std::size_t t = target(at);
          std::size_t start = t;
          while (start > 0 && !item_at(start)) --start;
          const Item* real = t < kTableSize ? item_at(start) : nullptr;
          if (!real || t >= start + real->size || !real->writable || is_indirect_data(t) ||
              (real->eeprom && torque()))
            return StatusError::access_error;
          if (pass == 1) table[t] = data[at - address];
          at += 1;
          continue;
        }
        if (pass == 0) {
          if (value < item->lo || value > item->hi) return StatusError::data_range_error;
          if (at == kAddrGoalPosition || at == kAddrGoalVelocity || at == kAddrGoalPwm) {
            if (watchdog_tripped()) return StatusError::data_range_error;
          }
          if (at == kAddrGoalPosition &&
              (raw < get(kAddrMinPosition, 4) || raw > get(kAddrMaxPosition, 4)))
            return StatusError::data_limit_error;
          if (at == kAddrTorqueEnable && value == 1 && shutdown_bits()) return StatusError::result_fail;
          if (at == kAddrBusWatchdog && watchdog_tripped() && value != 0) return StatusError::data_range_error;
        } else {
          set(at, item->size, raw);
        }
        at += item->size;
      }
    }
    return StatusError::none;
  }
};

struct Emulator::Reply {
  std::vector<std::uint8_t> bytes;
  std::int64_t delay_ns = 0;  // the servo's return delay
  bool drop = false;
  bool corrupt = false;
};

// ---- life cycle -------------------------------------------------------------------------

Emulator::Emulator(std::shared_ptr<const models::RobotModel> model, EmulatorOptions options)
    : model_(std::move(model)), options_(std::move(options)), rng_(options_.seed), supply_v_(options_.supply_v) {
  if (!model_ || static_cast<int>(model_->joints.size()) != kJointCount)
    throw std::invalid_argument("bus emulator: the model needs 12 joints");
  models::validate_faults(*model_, options_.faults);
  user_faults_ = options_.faults;
  for (int j = 0; j < kJointCount; ++j) {
    const int id = options_.ids[j];
    if (id < 0 || id > kMaxId) throw std::invalid_argument("bus emulator: id " + std::to_string(id) + " out of 0..252");
    for (int k = 0; k < j; ++k)
      if (options_.ids[k] == id) throw std::invalid_argument("bus emulator: id " + std::to_string(id) + " twice");
    if (options_.directions[j] != 1 && options_.directions[j] != -1)
      throw std::invalid_argument("bus emulator: directions are +1 or -1");
  }
  servos_.resize(kJointCount);
  for (int j = 0; j < kJointCount; ++j) {
    Servo& s = servos_[j];
    s.joint = j;
    s.set(kAddrModelNumber, 2, kModelNumber);
    s.table[kAddrFirmwareVersion] = 48;
    s.table[kAddrId] = static_cast<std::uint8_t>(options_.ids[j]);
    s.table[kAddrBaudRate] = static_cast<std::uint8_t>(options_.baud_register);
    s.table[kAddrReturnDelay] = static_cast<std::uint8_t>(std::clamp(options_.return_delay_register, 0, 254));
    s.table[kAddrOperatingMode] = 3;
    s.table[kAddrShadowId] = 255;
    s.table[kAddrProtocolType] = 2;
    s.set(kAddrMovingThreshold, 4, 10);
    // the model's shutdown temperature (the XL430's factory value is 72 °C)
    s.table[kAddrTemperatureLimit] =
        static_cast<std::uint8_t>(std::clamp<long>(std::lround(model_->joints[j].servo.shutdown_c), 0, 100));
    s.set(kAddrMaxVoltage, 2, 140);
    s.set(kAddrMinVoltage, 2, 60);
    s.set(kAddrPwmLimit, 2, 885);
    s.set(kAddrVelocityLimit, 4, 265);
    s.set(kAddrMaxPosition, 4, 4095);
    s.set(kAddrMinPosition, 4, 0);
    s.table[kAddrShutdown] = kDefaultShutdown;
    const auto start = static_cast<std::uint32_t>(std::lround(units_to_ticks(j, model_->joints[j].start_units)));
    s.reset_ram(start);
    s.last_present_ticks = start;
  }
  body_ = std::make_unique<SimHal>(model_, options_.sim);
}

Emulator::~Emulator() { stop(); }

void Emulator::start() {
  master_fd_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (master_fd_ < 0) throw std::runtime_error(std::string("posix_openpt: ") + std::strerror(errno));
  char name[256];
  if (::grantpt(master_fd_) != 0 || ::unlockpt(master_fd_) != 0 || ::ptsname_r(master_fd_, name, sizeof name) != 0) {
    const std::string why = std::strerror(errno);
    ::close(master_fd_);
    master_fd_ = -1;
    throw std::runtime_error("pseudo-terminal: " + why);
  }
  slave_path_ = name;
  slave_fd_ = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (slave_fd_ >= 0) {
    termios t{};
    if (::tcgetattr(slave_fd_, &t) == 0) {
      ::cfmakeraw(&t);
      t.c_cflag |= CLOCAL | CREAD;
      ::cfsetspeed(&t, speed_of(baud_of_register(options_.baud_register)));
      ::tcsetattr(slave_fd_, TCSANOW, &t);
    }
  }
  if (!options_.link.empty()) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path link(options_.link);
    if (fs::is_symlink(fs::symlink_status(link, ec))) {
      fs::remove(link, ec);
    } else if (fs::exists(fs::symlink_status(link, ec))) {
      stop();
      throw std::runtime_error(options_.link + " exists and is not a symbolic link: not replaced");
    }
    fs::create_symlink(slave_path_, link, ec);
    if (ec) {
      stop();
      throw std::runtime_error("cannot link " + options_.link + " -> " + slave_path_ + ": " + ec.message());
    }
    linked_ = true;
  }
  stop_ = false;
  physics_ready_ = 0;
  physics_ = std::thread([this] { physics_thread(); });
  {
    // A servo answers with its present values from power-up: the bus opens once the body's
    // first frame is in the control table.
    std::unique_lock lock(mutex_);
    if (!physics_ready_cv_.wait_for(lock, std::chrono::seconds(10), [this] { return physics_ready_ != 0; }) ||
        physics_ready_ < 0) {
      lock.unlock();
      stop();
      throw std::runtime_error("bus emulator: the simulated body did not start (see the log)");
    }
  }
  bus_ = std::thread([this] { bus_thread(); });
}

void Emulator::stop() {
  stop_ = true;
  if (bus_.joinable()) bus_.join();
  if (physics_.joinable()) physics_.join();
  if (linked_) {
    std::error_code ec;
    if (std::filesystem::read_symlink(options_.link, ec) == slave_path_) std::filesystem::remove(options_.link, ec);
    linked_ = false;
  }
  if (slave_fd_ >= 0) ::close(slave_fd_);
  if (master_fd_ >= 0) ::close(master_fd_);
  slave_fd_ = master_fd_ = -1;
}

// ---- units ------------------------------------------------------------------------------

// ticks = 2048 + direction * angle(units + horn offset) * 4096 / 2pi, angle the model's
// joint angle of those units; and back.
double Emulator::units_to_ticks(int joint, double units) const noexcept {
  const models::Joint& j = model_->joints[joint];
  const double angle = j.angle_of(units + options_.offsets_units[joint]);
  return kCentreTicks + options_.directions[joint] * angle * kTicksPerTurn / kTwoPi;
}

double Emulator::ticks_to_units(int joint, double ticks) const noexcept {
  const models::Joint& j = model_->joints[joint];
  const double angle = options_.directions[joint] * (ticks - kCentreTicks) * kTwoPi / kTicksPerTurn;
  return j.units_of(angle) - options_.offsets_units[joint];
}

int Emulator::servo_of_id(int id) const noexcept {
  for (int j = 0; j < kJointCount; ++j)
    if (servos_[j].id() == id) return j;
  return -1;
}

// ---- the bus ----------------------------------------------------------------------------

void Emulator::bus_thread() noexcept {
  set_realtime(options_.realtime_priority, "bus");
  std::uint8_t buffer[4096];
  std::int64_t waiting_since = 0;  // when the oldest unparsed byte arrived
  while (!stop_.load(std::memory_order_relaxed)) {
    pollfd p{master_fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, 20);
    const std::int64_t now = now_ns();
    if (ready > 0 && (p.revents & POLLIN)) {
      const ssize_t n = ::read(master_fd_, buffer, sizeof buffer);
      if (n > 0) {
        if (rx_.empty()) waiting_since = now;
        rx_.insert(rx_.end(), buffer, buffer + n);
      }
    } else if (ready > 0) {
      ::usleep(1000);  // POLLHUP without a client: wait for one
    }
    if (rx_.empty()) continue;
    // the line's speed is the client's (the slave's termios); servos at another baud
    // rate see only noise
    termios t{};
    long line_bps = baud_of_register(options_.baud_register);
    if (::tcgetattr(master_fd_, &t) == 0) line_bps = bits_per_second(::cfgetospeed(&t));
    bool any_hears = false;
    {
      std::lock_guard lock(mutex_);
      for (const Servo& s : servos_) any_hears |= baud_of_register(s.table[kAddrBaudRate]) == line_bps;
      if (!any_hears) counters_.baud_mismatch_bytes += rx_.size();
    }
    if (!any_hears) {
      if (!warned_baud_) log::warn("emulator.baud_mismatch", {{"line_bps", std::to_string(line_bps)},
                                                              {"note", "no servo uses this baud rate: bytes ignored"}});
      warned_baud_ = true;
      rx_.clear();
      continue;
    }
    handle_bytes(now);
    // A packet that never completes (a corrupt LEN): after 20 ms skip a byte and look
    // for the next header, as a servo's receive timeout does.
    if (!rx_.empty() && now - waiting_since > 20'000'000) {
      rx_.erase(rx_.begin());
      waiting_since = now;
      handle_bytes(now);
    }
    if (rx_.empty()) waiting_since = now;
  }
}

void Emulator::handle_bytes(std::int64_t now) {
  std::array<std::uint8_t, kMaxPacketSize> body{};
  while (!rx_.empty()) {
    const std::size_t start = find_header(rx_);
    rx_.erase(rx_.begin(), rx_.begin() + static_cast<long>(start));
    if (rx_.empty()) return;
    Packet p;
    const ParseResult r = parse_packet(rx_, body, p);
    if (r == ParseResult::incomplete) return;
    if (r == ParseResult::ok) {
      handle_packet(rx_.data(), p.size, now);
      rx_.erase(rx_.begin(), rx_.begin() + static_cast<long>(p.size));
      continue;
    }
    std::vector<Reply> replies;
    {
      std::lock_guard lock(mutex_);
      ++counters_.bad_packets;
      // a bad CRC: the servo it was for (if the id survived) says so
      if (r == ParseResult::bad_crc && rx_.size() > 4) {
        const int j = servo_of_id(rx_[4]);
        if (j >= 0 && !servos_[j].silent && now >= servos_[j].booting_until &&
            servos_[j].table[kAddrStatusReturnLevel] >= 1) {
          Servo& s = servos_[j];
          Reply reply;
          reply.bytes.resize(status_size(0) + 4);
          const std::uint8_t error = static_cast<std::uint8_t>(StatusError::crc_error) |
                                     (s.table[kAddrHardwareErrorStatus] ? kAlertBit : 0);
          reply.bytes.resize(build_status(reply.bytes, s.id(), error, {}));
          reply.delay_ns = static_cast<std::int64_t>(s.table[kAddrReturnDelay]) * 2000;
          replies.push_back(std::move(reply));
        }
      }
    }
    const std::size_t skip = (r == ParseResult::bad_crc || r == ParseResult::bad_stuffing) && p.size > 0 ? p.size : 1;
    const double byte_ns = 1e10 / static_cast<double>(baud_of_register(options_.baud_register));
    const std::int64_t end = std::max(now, wire_free_ns_) + static_cast<std::int64_t>(skip * byte_ns);
    rx_.erase(rx_.begin(), rx_.begin() + static_cast<long>(std::min(skip, rx_.size())));
    if (!replies.empty()) send_replies(replies, end);
  }
}

void Emulator::handle_packet(const std::uint8_t* bytes, std::size_t size, std::int64_t arrived_ns) {
  std::array<std::uint8_t, kMaxPacketSize> body{};
  Packet p;
  if (parse_packet(std::span<const std::uint8_t>(bytes, size), body, p) != ParseResult::ok) return;
  const double byte_ns = 1e10 / static_cast<double>(baud_of_register(options_.baud_register));
  // the instruction's last byte on the wire: the line may still carry our last reply
  const std::int64_t end = std::max(arrived_ns, wire_free_ns_) + static_cast<std::int64_t>(size * byte_ns);
  std::vector<Reply> replies;
  {
    std::lock_guard lock(mutex_);
    ++counters_.packets;
    execute(p.id, p.instruction, p.params.data(), p.params.size(), replies, arrived_ns);
  }
  wire_free_ns_ = std::max(wire_free_ns_, end);
  send_replies(replies, end);
}

void Emulator::send_replies(std::vector<Reply>& replies, std::int64_t end_of_instruction_ns) {
  const double byte_ns = 1e10 / static_cast<double>(baud_of_register(options_.baud_register));
  std::int64_t t = end_of_instruction_ns;
  std::uint64_t collided = 0;
  for (Reply& r : replies) {
    if (collided > 0) {  // the rest of a cut chain: gone, and no time on the line
      r.drop = true;
      ++collided;
      continue;
    }
    t += r.delay_ns;
    if (!r.drop) t += static_cast<std::int64_t>(r.bytes.size() * byte_ns);
    if (options_.pace) sleep_until(t);
    // The client speaking while servos still answer is a collision on a half-duplex
    // line: what was left to say is lost (and nothing piles up behind it).
    pollfd p{master_fd_, POLLIN, 0};
    if (::poll(&p, 1, 0) > 0 && (p.revents & POLLIN)) {
      r.drop = true;
      ++collided;
      t = now_ns();
      continue;
    }
    if (r.drop) continue;
    if (r.corrupt && r.bytes.size() >= 2) r.bytes[r.bytes.size() - 2] ^= 0x5A;  // the CRC's low byte
    std::size_t done = 0;
    while (done < r.bytes.size()) {
      const ssize_t n = ::write(master_fd_, r.bytes.data() + done, r.bytes.size() - done);
      if (n <= 0) break;  // the client reads nothing: the line drops it
      done += static_cast<std::size_t>(n);
    }
  }
  wire_free_ns_ = std::max(wire_free_ns_, t);
  std::lock_guard lock(mutex_);
  counters_.collisions += collided;
  for (const Reply& r : replies) {
    if (r.drop) ++counters_.dropped;
    else ++counters_.replies;
    if (r.corrupt && !r.drop) ++counters_.corrupted;
  }
}

// Under mutex_. Runs the instruction on every servo that hears it; the status packets to
// send go to `replies`, in the order the servos send them.
void Emulator::execute(std::uint8_t id, std::uint8_t inst, const std::uint8_t* params, std::size_t n,
                       std::vector<Reply>& replies, std::int64_t now) {
  termios t{};
  long line_bps = baud_of_register(options_.baud_register);
  if (::tcgetattr(master_fd_, &t) == 0) line_bps = bits_per_second(::cfgetospeed(&t));
  const auto hears = [&](const Servo& s) {
    return !s.silent && now >= s.booting_until && baud_of_register(s.table[kAddrBaudRate]) == line_bps;
  };
  const bool broadcast = id == kBroadcastId;
  for (Servo& s : servos_)
    if (hears(s) && (broadcast || s.id() == id)) s.last_packet_ns = now;

  const auto reply = [&](Servo& s, StatusError error, std::span<const std::uint8_t> data) {
    Reply r;
    r.bytes.resize(kMaxPacketSize);
    const std::uint8_t e = static_cast<std::uint8_t>(error) | (s.table[kAddrHardwareErrorStatus] ? kAlertBit : 0);
    r.bytes.resize(build_status(r.bytes, s.id(), e, data));
    r.delay_ns = static_cast<std::int64_t>(s.table[kAddrReturnDelay]) * 2000;
    std::uniform_real_distribution<double> u(0, 1);
    r.drop = s.drop > 0 && u(rng_) < s.drop;
    r.corrupt = s.corrupt > 0 && u(rng_) < s.corrupt;
    replies.push_back(std::move(r));
  };
  const auto srl = [](const Servo& s) { return s.table[kAddrStatusReturnLevel]; };
  const auto read_reply = [&](Servo& s, std::size_t address, std::size_t length) {
    std::array<std::uint8_t, kTableSize> data{};
    const StatusError e = s.read(address, length, data.data());
    if (srl(s) < 1) return;
    reply(s, e, e == StatusError::none ? std::span<const std::uint8_t>(data.data(), length) : std::span<const std::uint8_t>{});
  };
  const auto reboot = [&](Servo& s) {
    s.reset_ram(static_cast<std::uint32_t>(std::lround(s.last_present_ticks)));
    s.forced_errors = 0;
    s.booting_until = now + static_cast<std::int64_t>(options_.boot_s * 1e9);
    ++s.reboots;
    faults_dirty_ = true;
  };

  if (broadcast) {
    switch (inst) {
      case instruction::ping: {
        // every servo answers, in id order, each after the one before and its return delay
        std::vector<Servo*> order;
        for (Servo& s : servos_)
          if (hears(s)) order.push_back(&s);
        std::sort(order.begin(), order.end(), [](const Servo* a, const Servo* b) { return a->id() < b->id(); });
        for (Servo* s : order) {
          const std::uint8_t info[3] = {static_cast<std::uint8_t>(kModelNumber & 0xFF),
                                        static_cast<std::uint8_t>(kModelNumber >> 8), s->table[kAddrFirmwareVersion]};
          reply(*s, StatusError::none, info);
        }
        return;
      }
      case instruction::sync_read: {
        if (n < 5) return;
        const std::size_t address = params[0] | (params[1] << 8), length = params[2] | (params[3] << 8);
        for (std::size_t k = 4; k < n; ++k) {
          const int j = servo_of_id(params[k]);
          if (j >= 0 && hears(servos_[j])) read_reply(servos_[j], address, length);
        }
        return;
      }
      case instruction::bulk_read: {
        for (std::size_t k = 0; k + 5 <= n; k += 5) {
          const int j = servo_of_id(params[k]);
          const std::size_t address = params[k + 1] | (params[k + 2] << 8), length = params[k + 3] | (params[k + 4] << 8);
          if (j >= 0 && hears(servos_[j])) read_reply(servos_[j], address, length);
        }
        return;
      }
      case instruction::sync_write: {
        if (n < 4) return;
        const std::size_t address = params[0] | (params[1] << 8), length = params[2] | (params[3] << 8);
        if (length == 0) return;
        for (std::size_t k = 4; k + 1 + length <= n; k += 1 + length) {
          const int j = servo_of_id(params[k]);
          if (j >= 0 && hears(servos_[j])) {
            const bool torque_before = servos_[j].torque();
            servos_[j].write(address, params + k + 1, length);
            if (servos_[j].torque() != torque_before) faults_dirty_ = true;
          }
        }
        return;
      }
      case instruction::bulk_write: {
        for (std::size_t k = 0; k + 5 <= n;) {
          const int j = servo_of_id(params[k]);
          const std::size_t address = params[k + 1] | (params[k + 2] << 8), length = params[k + 3] | (params[k + 4] << 8);
          if (k + 5 + length > n) break;
          if (j >= 0 && hears(servos_[j])) {
            const bool torque_before = servos_[j].torque();
            servos_[j].write(address, params + k + 5, length);
            if (servos_[j].torque() != torque_before) faults_dirty_ = true;
          }
          k += 5 + length;
        }
        return;
      }
      case instruction::write:
        if (n >= 3)
          for (Servo& s : servos_)
            if (hears(s)) {
              const bool torque_before = s.torque();
              s.write(params[0] | (params[1] << 8), params + 2, n - 2);
              if (s.torque() != torque_before) faults_dirty_ = true;
            }
        return;
      case instruction::action:
        for (Servo& s : servos_)
          if (hears(s) && s.registered) {
            s.write(s.registered_address, s.registered_data.data(), s.registered_data.size());
            s.registered = false;
            s.table[kAddrRegisteredInstruction] = 0;
            faults_dirty_ = true;
          }
        return;
      case instruction::reboot:
        for (Servo& s : servos_)
          if (hears(s)) reboot(s);
        return;
      default:
        return;  // nothing answers a broadcast
    }
  }

  const int j = servo_of_id(id);
  if (j < 0 || !hears(servos_[j])) return;
  Servo& s = servos_[j];
  switch (inst) {
    case instruction::ping: {
      const std::uint8_t info[3] = {static_cast<std::uint8_t>(kModelNumber & 0xFF),
                                    static_cast<std::uint8_t>(kModelNumber >> 8), s.table[kAddrFirmwareVersion]};
      reply(s, StatusError::none, info);  // whatever the Status Return Level
      return;
    }
    case instruction::read:
      if (n != 4) {
        if (srl(s) >= 1) reply(s, StatusError::instruction_error, {});
        return;
      }
      read_reply(s, params[0] | (params[1] << 8), params[2] | (params[3] << 8));
      return;
    case instruction::write:
    case instruction::reg_write: {
      StatusError e = StatusError::instruction_error;
      if (n >= 3) {
        const std::size_t address = params[0] | (params[1] << 8);
        if (inst == instruction::write) {
          const bool torque_before = s.torque();
          e = s.write(address, params + 2, n - 2);
          if (s.torque() != torque_before) faults_dirty_ = true;
        } else {
          s.registered = true;
          s.registered_address = static_cast<std::uint16_t>(address);
          s.registered_data.assign(params + 2, params + n);
          s.table[kAddrRegisteredInstruction] = 1;
          e = StatusError::none;
        }
      }
      if (srl(s) == 2) reply(s, e, {});
      return;
    }
    case instruction::action: {
      StatusError e = StatusError::instruction_error;  // Action without Reg Write
      if (s.registered) {
        e = s.write(s.registered_address, s.registered_data.data(), s.registered_data.size());
        s.registered = false;
        s.table[kAddrRegisteredInstruction] = 0;
        faults_dirty_ = true;
      }
      if (srl(s) == 2) reply(s, e, {});
      return;
    }
    case instruction::reboot:
      if (srl(s) == 2) reply(s, StatusError::none, {});
      reboot(s);
      return;
    case instruction::factory_reset:
    case instruction::clear:
      // not emulated: a robot's servos are set up once, by hand
      if (srl(s) == 2) reply(s, StatusError::result_fail, {});
      return;
    default:
      if (srl(s) == 2) reply(s, StatusError::instruction_error, {});
      return;
  }
}

// ---- the body ---------------------------------------------------------------------------

void Emulator::physics_thread() noexcept {
  set_realtime(options_.realtime_priority > 1 ? options_.realtime_priority - 1 : 0, "physics");
  try {
    body_->on_configure();
    body_->on_activate();  // the ODE world belongs to this thread
  } catch (const std::exception& e) {
    log::error("emulator.body_failed", {{"what", e.what()}});
    {
      std::lock_guard lock(mutex_);
      physics_ready_ = -1;
    }
    physics_ready_cv_.notify_all();
    return;
  }
  // A real body does not wait for a late process: ticks that start late are caught up
  // back to back (the body keeps the wall's time, the goals it sees jump as a real
  // servo's would), up to kMaxCatchUp periods behind; beyond that they are lost.
  constexpr std::int64_t kMaxCatchUp = 25;  // 200 ms at 125 Hz
  const auto period = static_cast<std::int64_t>(1e9 / model_->world.control_hz);
  std::int64_t next = now_ns();
  while (!stop_.load(std::memory_order_relaxed)) {
    physics_tick(now_ns());
    next += period;
    const std::int64_t now = now_ns();
    if (now > next + period) {
      std::lock_guard lock(mutex_);
      ++counters_.late_ticks;
      if (now > next + kMaxCatchUp * period) {
        counters_.lost_ticks += static_cast<std::uint64_t>((now - next) / period);
        next = now;
      }
    }
    sleep_until(next);  // at once while behind
  }
  body_->on_deactivate();
}

void Emulator::update_limp_faults() {
  models::FaultSet desired;
  std::array<bool, kJointCount> limp{};
  {
    std::lock_guard lock(mutex_);
    if (!faults_dirty_) return;
    faults_dirty_ = false;
    for (int j = 0; j < kJointCount; ++j) limp[j] = !servos_[j].torque();
    desired = user_faults_;
  }
  // A servo without torque is a limp joint; a locked joint stays locked (the gear, not
  // the motor, holds it), and a weak or limp fault is superseded while the torque is off.
  std::vector<models::Fault> faults;
  for (const models::Fault& f : desired.faults()) {
    const int j = model_->joint_index(f.target);
    if (j >= 0 && limp[j] && (f.kind == models::FaultKind::weak || f.kind == models::FaultKind::limp)) continue;
    faults.push_back(f);
  }
  for (int j = 0; j < kJointCount; ++j) {
    if (!limp[j] || desired.find(model_->joints[j].name, models::FaultKind::locked)) continue;
    faults.push_back({model_->joints[j].name, models::FaultKind::limp, {}});
  }
  try {
    const models::FaultSet next(std::move(faults));
    body_->clear_all();
    body_->inject(next);
    std::lock_guard lock(mutex_);
    limp_applied_ = limp;
  } catch (const std::exception& e) {
    log::error("emulator.body_faults_refused", {{"what", e.what()}});
  }
}

void Emulator::physics_tick(std::int64_t now) {
  Command command;
  bool all_torque = true;
  {
    std::lock_guard lock(mutex_);
    for (int j = 0; j < kJointCount; ++j) {
      const Servo& s = servos_[j];
      all_torque &= s.torque();
      const double units = ticks_to_units(j, s.get(kAddrGoalPosition, 4));
      command.targets[j] = static_cast<std::uint8_t>(std::clamp<long>(std::lround(units), 0, 255));
    }
  }
  if (!body_started_ && (all_torque || !options_.hold_until_torque)) {
    body_started_ = true;
    log::info("emulator.body_started", {{"note", "every servo holds its joint: the robot stands on its own"}});
  }
  if (body_started_) {
    update_limp_faults();
    body_->write(command);
  }
  Frame frame;
  if (body_->read(frame) != Status::ok) return;

  const double dt = 1.0 / model_->world.control_hz;
  std::lock_guard lock(mutex_);
  if (body_started_) ++counters_.physics_ticks;
  for (int j = 0; j < kJointCount; ++j) {
    Servo& s = servos_[j];
    const JointReading& r = frame.joints[j];
    const double ticks = std::clamp(units_to_ticks(j, r.position_units), 0.0, 4095.0);
    const auto present = static_cast<std::uint32_t>(std::lround(ticks));
    const double rpm = (ticks - s.last_present_ticks) / kTicksPerTurn / dt * 60.0;
    s.last_present_ticks = ticks;
    const auto velocity = static_cast<std::int32_t>(std::lround(rpm / kRpmPerVelocityUnit));
    s.set(kAddrPresentPosition, 4, present);
    s.set(kAddrPresentVelocity, 4, static_cast<std::uint32_t>(velocity));
    const double load = options_.directions[j] * std::clamp(r.load, -1.0, 1.0);
    s.set(kAddrPresentLoad, 2, static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(load * 1000))));
    s.set(kAddrPresentPwm, 2, static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(load * 885))));
    s.table[kAddrPresentTemperature] = static_cast<std::uint8_t>(std::clamp<long>(std::lround(r.temperature_c), 0, 255));
    const auto volts = static_cast<std::uint32_t>(std::lround(supply_v_ * 10));
    s.set(kAddrPresentInputVoltage, 2, volts);
    s.set(kAddrRealtimeTick, 2, static_cast<std::uint32_t>((now / 1'000'000) % 32768));
    s.table[kAddrMoving] = std::abs(velocity) > static_cast<std::int32_t>(s.get(kAddrMovingThreshold, 4)) ? 1 : 0;
    s.set(kAddrPositionTrajectory, 4, s.get(kAddrGoalPosition, 4));

    // Hardware Error Status: the conditions now, the shutdown ones latched until reboot.
    std::uint8_t live = s.forced_errors;
    if (s.table[kAddrPresentTemperature] >= s.table[kAddrTemperatureLimit]) live |= kErrorOverheating;
    if (body_started_ && (r.errors & kJointOverload) && s.torque()) live |= kErrorOverload;
    if (volts > s.get(kAddrMaxVoltage, 2) || volts < s.get(kAddrMinVoltage, 2)) live |= kErrorInputVoltage;
    const std::uint8_t latched = s.table[kAddrHardwareErrorStatus] & s.table[kAddrShutdown];
    s.table[kAddrHardwareErrorStatus] = latched | live;
    if (s.shutdown_bits() && s.torque()) {
      s.table[kAddrTorqueEnable] = 0;
      faults_dirty_ = true;
    }
    // Bus Watchdog: torque on and no packet for N x 20 ms: hold here, refuse goals.
    const std::uint8_t wd = s.table[kAddrBusWatchdog];
    if (wd >= 1 && wd <= 127 && s.torque() && now - s.last_packet_ns > static_cast<std::int64_t>(wd) * 20'000'000) {
      s.table[kAddrBusWatchdog] = 0xFF;
      s.set(kAddrGoalPosition, 4, present);
    }
  }
  if (physics_ready_ == 0) {
    physics_ready_ = 1;
    physics_ready_cv_.notify_all();
  }
}

// ---- faults -----------------------------------------------------------------------------

void Emulator::set_drop_probability(int servo, double p) {
  std::lock_guard lock(mutex_);
  for (Servo& s : servos_)
    if (servo < 0 || s.joint == servo) s.drop = std::clamp(p, 0.0, 1.0);
}

void Emulator::set_corrupt_probability(int servo, double p) {
  std::lock_guard lock(mutex_);
  for (Servo& s : servos_)
    if (servo < 0 || s.joint == servo) s.corrupt = std::clamp(p, 0.0, 1.0);
}

void Emulator::set_silent(int servo, bool silent) {
  std::lock_guard lock(mutex_);
  for (Servo& s : servos_)
    if (servo < 0 || s.joint == servo) s.silent = silent;
}

void Emulator::raise_hardware_error(int servo, std::uint8_t bits) {
  std::lock_guard lock(mutex_);
  for (Servo& s : servos_)
    if (servo < 0 || s.joint == servo) s.forced_errors |= bits;
}

void Emulator::set_supply_voltage(double volts) {
  std::lock_guard lock(mutex_);
  supply_v_ = volts;
}

void Emulator::clear_bus_faults() {
  std::lock_guard lock(mutex_);
  for (Servo& s : servos_) s.drop = s.corrupt = 0, s.silent = false;
}

void Emulator::inject_body(const models::FaultSet& faults) {
  std::lock_guard lock(mutex_);
  const models::FaultSet next = user_faults_.with(faults);
  models::validate_faults(*model_, next);
  user_faults_ = next;
  faults_dirty_ = true;
}

void Emulator::clear_body(const models::FaultSet& faults) {
  std::lock_guard lock(mutex_);
  user_faults_ = user_faults_.without(faults);
  faults_dirty_ = true;
}

void Emulator::clear_body_all() {
  std::lock_guard lock(mutex_);
  user_faults_ = {};
  faults_dirty_ = true;
}

int Emulator::parse_servo(const std::string& word) const {
  if (word == "all") return -1;
  const int j = model_->joint_index(word);
  if (j >= 0) return j;
  std::string digits = word.rfind("id:", 0) == 0 ? word.substr(3) : word;
  if (!digits.empty() && std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    std::lock_guard lock(mutex_);
    const int k = servo_of_id(std::stoi(digits));
    if (k >= 0) return k;
  }
  throw std::invalid_argument("no servo '" + word + "' (a joint name, a servo id, or all)");
}

std::string Emulator::command(const std::string& line) {
  std::istringstream in(line);
  std::string verb;
  in >> verb;
  std::string rest;
  std::getline(in, rest);
  const auto trim = [](std::string s) {
    const auto a = s.find_first_not_of(" \t\r\n");
    if (a == std::string::npos) return std::string();
    return s.substr(a, s.find_last_not_of(" \t\r\n") - a + 1);
  };
  rest = trim(rest);
  std::istringstream args(rest);
  const auto servo_name = [&](int servo) { return servo < 0 ? std::string("all") : model_->joints[servo].name; };
  const auto probability = [&]() {
    double p = -1;
    if (!(args >> p) || p < 0 || p > 1) throw std::invalid_argument(verb + ": expected a probability 0..1");
    return p;
  };
  const auto servo_arg = [&](bool optional) {
    std::string w;
    if (!(args >> w)) {
      if (optional) return -1;
      throw std::invalid_argument(verb + ": expected a servo (joint name, id, or all)");
    }
    return parse_servo(w);
  };
  if (verb == "drop" || verb == "corrupt") {
    const double p = probability();
    const int servo = servo_arg(true);
    if (verb == "drop") set_drop_probability(servo, p);
    else set_corrupt_probability(servo, p);
    return verb + " " + std::to_string(p) + " on " + servo_name(servo);
  }
  if (verb == "silence" || verb == "answer") {
    const int servo = servo_arg(false);
    set_silent(servo, verb == "silence");
    return servo_name(servo) + (verb == "silence" ? " stops answering" : " answers again");
  }
  if (verb == "overheat" || verb == "overload" || verb == "shock") {
    const int servo = servo_arg(false);
    raise_hardware_error(servo, verb == "overheat" ? kErrorOverheating : verb == "overload" ? kErrorOverload
                                                                                             : kErrorElectricalShock);
    return servo_name(servo) + " " + verb + " (shutdown until reboot)";
  }
  if (verb == "voltage") {
    double v = 0;
    if (!(args >> v) || v < 0 || v > 30) throw std::invalid_argument("voltage: expected volts 0..30");
    set_supply_voltage(v);
    return "supply " + std::to_string(v) + " V";
  }
  if (verb == "fault") {
    inject_body(models::FaultSet::parse(rest));
    return "body faults: " + truth().body.injected.to_string();
  }
  if (verb == "clear") {
    if (rest == "all") clear_body_all();
    else clear_body(models::FaultSet::parse(rest));
    std::lock_guard lock(mutex_);
    return "body faults: " + user_faults_.to_string();
  }
  if (verb == "bus-ok") {
    clear_bus_faults();
    return "bus faults cleared";
  }
  if (verb == "status") {
    const EmulatorTruth t = truth();
    std::ostringstream out;
    out << "walked_m=" << t.body.forward_m << " falls=" << t.body.falls << " packets=" << t.packets
        << " replies=" << t.replies;
    return out.str();
  }
  throw std::invalid_argument("unknown command '" + verb +
                              "' (drop, corrupt, silence, answer, overheat, overload, shock, voltage, fault, clear, "
                              "bus-ok, status)");
}

EmulatorTruth Emulator::truth() const {
  EmulatorTruth t;
  models::FaultSet asked;
  {
    std::lock_guard lock(mutex_);
    t = counters_;
    asked = user_faults_;
    for (int j = 0; j < kJointCount; ++j) {
      const Servo& s = servos_[j];
      EmulatorServoTruth& o = t.servos[j];
      o.id = s.id();
      o.torque = s.torque();
      o.hardware_error = s.table[kAddrHardwareErrorStatus];
      o.temperature_c = s.table[kAddrPresentTemperature];
      o.silent = s.silent;
      o.watchdog_tripped = s.watchdog_tripped();
      o.goal_ticks = s.get(kAddrGoalPosition, 4);
      o.present_ticks = s.get(kAddrPresentPosition, 4);
      o.reboots = s.reboots;
      o.return_delay_register = s.table[kAddrReturnDelay];
      o.min_position = s.get(kAddrMinPosition, 4);
      o.max_position = s.get(kAddrMaxPosition, 4);
      o.watchdog = s.table[kAddrBusWatchdog];
    }
  }
  t.body = body_->truth();
  t.body.injected = asked;  // the body faults asked for, not the limp of a servo without torque
  t.body_started = body_started_.load();
  return t;
}

}  // namespace regait::hal::dynamixel
