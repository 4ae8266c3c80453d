#include "hal/dynamixel/dynamixel_hal.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>

#include "base/log.hpp"
#include "hal/dynamixel/xl430.hpp"

namespace regait::hal::dynamixel {

namespace {

using namespace xl430;

// The state block every tick reads: Indirect Data 1..10, which configure points at
// Present Position (132..135), Present Load (126, 127), Present Temperature (146) and
// Present Input Voltage (144, 145) and Bus Watchdog (98: -1 once it has stopped the servo).
// 10 bytes a servo instead of the 21 of 126..146 (and a read of 98 besides).
constexpr std::array<std::uint16_t, 10> kIndirectTargets = {132, 133, 134, 135, 126, 127, 146, 144, 145, 98};
constexpr std::uint16_t kStateAddress = kAddrIndirectData1;
constexpr std::uint16_t kStateLength = kIndirectTargets.size();
constexpr std::size_t kPositionAt = 0, kLoadAt = 4, kTemperatureAt = 6, kVoltageAt = 7, kWatchdogAt = 9;
constexpr std::int64_t kLatencyNs = 1'000'000;  // adapter latency (an FTDI's timer at 1 ms) and scheduling slack
constexpr std::int64_t kMs = 1'000'000;
constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr std::uint32_t kAllJoints = (1u << kJointCount) - 1;
constexpr std::uint8_t kShutdownErrors = kErrorOverheating | kErrorOverload | kErrorElectricalShock | kErrorMotorEncoder;

std::string hex(std::uint8_t bits) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02X", bits);
  return b;
}

std::string error_names(std::uint8_t bits) {
  std::string out;
  const auto add = [&](std::uint8_t bit, const char* name) {
    if (!(bits & bit)) return;
    if (!out.empty()) out += ",";
    out += name;
  };
  add(kErrorInputVoltage, "input_voltage");
  add(kErrorOverheating, "overheating");
  add(kErrorMotorEncoder, "motor_encoder");
  add(kErrorElectricalShock, "electrical_shock");
  add(kErrorOverload, "overload");
  return out.empty() ? "none" : out;
}

void atomic_add(std::atomic<double>& a, double v) noexcept {
  a.store(a.load(std::memory_order_relaxed) + v, std::memory_order_relaxed);
}

}  // namespace

DynamixelHal::DynamixelHal(std::shared_ptr<const models::RobotModel> model, DynamixelOptions options)
    : model_(std::move(model)), options_(std::move(options)) {
  if (!model_ || static_cast<int>(model_->joints.size()) != kJointCount)
    throw std::invalid_argument("dynamixel: the model needs 12 joints");
  joint_of_id_.fill(-1);
  for (int j = 0; j < kJointCount; ++j) {
    const int id = options_.ids[j];
    if (id < 0 || id > kMaxId) throw std::invalid_argument("dynamixel: id " + std::to_string(id) + " out of 0..252");
    if (joint_of_id_[id] >= 0) throw std::invalid_argument("dynamixel: id " + std::to_string(id) + " used twice");
    joint_of_id_[id] = j;
    if (options_.directions[j] != 1 && options_.directions[j] != -1)
      throw std::invalid_argument("dynamixel: directions are +1 or -1");
    // EEPROM position limits: the joint's limits in ticks
    const models::Joint& joint = model_->joints[j];
    const double a = units_to_ticks(j, joint.units_of(joint.lo)), b = units_to_ticks(j, joint.units_of(joint.hi));
    min_ticks_[j] = static_cast<std::uint32_t>(std::clamp(std::floor(std::min(a, b)), 0.0, 4095.0));
    max_ticks_[j] = static_cast<std::uint32_t>(std::clamp(std::ceil(std::max(a, b)), 0.0, 4095.0));
  }
}

DynamixelHal::~DynamixelHal() = default;

// ---- units ------------------------------------------------------------------------------

double DynamixelHal::units_to_ticks(int joint, double units) const noexcept {
  const models::Joint& j = model_->joints[joint];
  return kCentreTicks + options_.directions[joint] * j.angle_of(units + options_.offsets_units[joint]) * kTicksPerTurn / kTwoPi;
}

double DynamixelHal::ticks_to_units(int joint, double ticks) const noexcept {
  const models::Joint& j = model_->joints[joint];
  return j.units_of(options_.directions[joint] * (ticks - kCentreTicks) * kTwoPi / kTicksPerTurn) -
         options_.offsets_units[joint];
}

std::uint32_t DynamixelHal::goal_ticks(int joint, std::uint8_t units) const noexcept {
  const double t = std::round(units_to_ticks(joint, units));
  return static_cast<std::uint32_t>(std::clamp(t, static_cast<double>(min_ticks_[joint]), static_cast<double>(max_ticks_[joint])));
}

std::int64_t DynamixelHal::byte_ns() const noexcept { return 10'000'000'000 / options_.baud; }

// ---- transactions -----------------------------------------------------------------------

bool DynamixelHal::send(std::span<const std::uint8_t> packet, std::int64_t deadline_ns) noexcept {
  return !packet.empty() && port_.write_all(packet, deadline_ns);
}

namespace {

// Takes the next status packet out of a receive buffer: 1 and `status` (its params valid
// until the next call), 0 when more bytes are needed. Refused packets are skipped and
// counted.
template <typename Count>
int pop_status(std::array<std::uint8_t, 2048>& rx, std::size_t& size, std::span<std::uint8_t> body, StatusPacket& status,
               Count&& count) noexcept {
  while (size > 0) {
    const std::size_t start = find_header(std::span<const std::uint8_t>(rx.data(), size));
    if (start > 0) {
      std::copy(rx.begin() + static_cast<long>(start), rx.begin() + static_cast<long>(size), rx.begin());
      size -= start;
    }
    if (size == 0) return 0;
    const ParseResult r = parse_status(std::span<const std::uint8_t>(rx.data(), size), body, status);
    if (r == ParseResult::incomplete) {
      if (size == rx.size()) {  // a packet longer than our buffer: drop its header
        std::copy(rx.begin() + 1, rx.begin() + static_cast<long>(size), rx.begin());
        --size;
        continue;
      }
      return 0;
    }
    const std::size_t used = status.size > 0 ? std::min(status.size, size) : 1;
    if (r == ParseResult::ok) {
      // params point into `body`, not rx: consuming the bytes is safe
      std::copy(rx.begin() + static_cast<long>(used), rx.begin() + static_cast<long>(size), rx.begin());
      size -= used;
      return 1;
    }
    count(r);
    const std::size_t skip = (r == ParseResult::bad_crc || r == ParseResult::bad_stuffing || r == ParseResult::not_status)
                                 ? used
                                 : 1;
    std::copy(rx.begin() + static_cast<long>(skip), rx.begin() + static_cast<long>(size), rx.begin());
    size -= skip;
  }
  return 0;
}

}  // namespace

bool DynamixelHal::receive_status(int id, int params, std::int64_t deadline_ns, std::span<std::uint8_t> out,
                                  std::uint8_t* error) noexcept {
  const auto count = [this](ParseResult r) {
    (r == ParseResult::bad_crc ? crc_errors_ : bad_packets_).fetch_add(1, std::memory_order_relaxed);
  };
  while (true) {
    StatusPacket s;
    while (pop_status(rx_, rx_size_, body_, s, count)) {
      if (s.id != id) continue;  // a late reply to something earlier
      if (params >= 0 && s.params.size() != static_cast<std::size_t>(params)) {
        if (s.processing_error() == StatusError::none) {
          bad_packets_.fetch_add(1, std::memory_order_relaxed);
          continue;
        }
      }
      if (error) *error = s.error;
      if (s.processing_error() != StatusError::none) status_errors_.fetch_add(1, std::memory_order_relaxed);
      const std::size_t n = std::min(out.size(), s.params.size());
      std::copy_n(s.params.begin(), n, out.begin());
      return s.processing_error() == StatusError::none;
    }
    const long n = port_.read_some(std::span<std::uint8_t>(rx_.data() + rx_size_, rx_.size() - rx_size_), deadline_ns);
    if (n <= 0) return false;
    rx_size_ += static_cast<std::size_t>(n);
  }
}

bool DynamixelHal::read_register(int joint, std::uint16_t address, std::uint16_t length, std::span<std::uint8_t> out,
                                 std::int64_t deadline_ns, std::uint8_t* error) noexcept {
  rx_size_ = 0;
  port_.flush_input();
  const std::size_t n = build_read(tx_, static_cast<std::uint8_t>(options_.ids[joint]), address, length);
  if (!send(std::span<const std::uint8_t>(tx_.data(), n), deadline_ns)) return false;
  return receive_status(options_.ids[joint], length, deadline_ns, out, error);
}

bool DynamixelHal::write_register(int joint, std::uint16_t address, std::span<const std::uint8_t> data,
                                  std::int64_t deadline_ns, std::uint8_t* error) noexcept {
  rx_size_ = 0;
  port_.flush_input();
  const std::size_t n = build_write(tx_, static_cast<std::uint8_t>(options_.ids[joint]), address, data);
  if (!send(std::span<const std::uint8_t>(tx_.data(), n), deadline_ns)) return false;
  return receive_status(options_.ids[joint], 0, deadline_ns, {}, error);
}

bool DynamixelHal::sync_write_byte(std::uint16_t address, std::uint8_t value) noexcept {
  std::array<std::uint8_t, kJointCount> ids{}, data{};
  for (int j = 0; j < kJointCount; ++j) ids[j] = static_cast<std::uint8_t>(options_.ids[j]), data[j] = value;
  const std::size_t n = build_sync_write(tx_, address, 1, ids, data);
  return send(std::span<const std::uint8_t>(tx_.data(), n), monotonic_ns() + 2 * kMs);
}

bool DynamixelHal::sync_write_goals(const std::array<std::uint32_t, kJointCount>& goals) noexcept {
  std::array<std::uint8_t, kJointCount> ids{};
  std::array<std::uint8_t, kJointCount * 4> data{};
  for (int j = 0; j < kJointCount; ++j) {
    ids[j] = static_cast<std::uint8_t>(options_.ids[j]);
    put32(data, 4 * j, goals[j]);
  }
  const std::size_t n = build_sync_write(tx_, kAddrGoalPosition, 4, ids, data);
  return send(std::span<const std::uint8_t>(tx_.data(), n), monotonic_ns() + 2 * kMs);
}

std::uint8_t DynamixelHal::watchdog_units() const noexcept {
  return static_cast<std::uint8_t>(options_.watchdog_ms <= 0 ? 0 : std::clamp((options_.watchdog_ms + 19) / 20, 1, 127));
}

void DynamixelHal::decode_state(int j, std::span<const std::uint8_t> block, std::uint8_t error) noexcept {
  JointState& s = joints_[j];
  const auto load = static_cast<std::int16_t>(get16(block, kLoadAt));
  const auto position = static_cast<std::int32_t>(get32(block, kPositionAt));
  s.position_units = ticks_to_units(j, position);
  s.load = options_.directions[j] * std::clamp(load * kLoadPerUnit, -1.0, 1.0);
  s.temperature_c = block[kTemperatureAt];
  s.voltage_v = get16(block, kVoltageAt) * 0.1;
  s.alert = (error & kAlertBit) != 0;
  // A trip is counted when it is seen, its clearing when it is done or seen done; a
  // watchdog that reads another value than the one armed (a re-arming whose replies came
  // too late, its second write lost) is armed again by handle_alerts, as a tripped one is.
  const std::uint8_t watchdog = block[kWatchdogAt];
  if (watchdog == 0xFF && !s.watchdog_tripped) watchdog_trips_.fetch_add(1, std::memory_order_relaxed);
  if (watchdog != 0xFF && s.watchdog_tripped)  // cleared by a write whose reply came too late
    push_event({Event::watchdog_cleared, static_cast<std::uint8_t>(j), 0, 0});
  s.watchdog_tripped = watchdog == 0xFF;
  s.watchdog_unarmed = torque_on_ && watchdog != 0xFF && watchdog != watchdog_units();
  s.answered = true;
  voltage_[j].store(s.voltage_v, std::memory_order_relaxed);
  if ((error & 0x7F) != 0) status_errors_.fetch_add(1, std::memory_order_relaxed);
}

std::uint32_t DynamixelHal::sync_read_state(std::uint32_t wanted, std::int64_t deadline_ns, bool fresh) noexcept {
  std::size_t size = 0;
  int count = 0;
  const std::uint8_t* packet = nullptr;
  if (wanted == kAllJoints && sync_read_size_ > 0) {
    packet = sync_read_packet_.data();
    size = sync_read_size_;
    count = kJointCount;
  } else {
    std::array<std::uint8_t, kJointCount> ids{};
    for (int j = 0; j < kJointCount; ++j)
      if (wanted & (1u << j)) ids[count++] = static_cast<std::uint8_t>(options_.ids[j]);
    size = build_sync_read(tx_, kStateAddress, kStateLength, std::span<const std::uint8_t>(ids.data(), count));
    packet = tx_.data();
  }
  // A retry keeps what came in meanwhile: a late reply to the first request is as fresh.
  if (fresh) {
    rx_size_ = 0;
    port_.flush_input();
  }
  if (!send(std::span<const std::uint8_t>(packet, size), deadline_ns)) {
    port_failed_ = true;
    return 0;
  }
  // The servos answer back to back: the first after the instruction's bytes and its return
  // delay, each next one a status time later. A line quiet for a status time and the
  // adapter's latency has nothing more to say: what is missing was lost.
  const std::int64_t reply_ns = static_cast<std::int64_t>(status_size(kStateLength)) * byte_ns() +
                                static_cast<std::int64_t>(options_.return_delay_us) * 1000;
  // The first reply may take longer (an adapter's latency, a pseudo-terminal's delivery:
  // up to a kernel tick, 4 ms, on the machine this was measured on); waiting for it costs
  // nothing that a retry could have saved: with nothing heard the tick is lost anyway.
  std::int64_t quiet_until = deadline_ns;
  const auto refused = [this](ParseResult r) {
    (r == ParseResult::bad_crc ? crc_errors_ : bad_packets_).fetch_add(1, std::memory_order_relaxed);
  };
  // The last servo asked for has answered: whoever has not, will not (they answer in the
  // order asked), and a retry can go at once.
  int last = -1;
  for (int j = 0; j < kJointCount; ++j)
    if (wanted & (1u << j)) last = j;
  std::uint32_t got = 0;
  bool chain_done = false;
  while (got != wanted && !chain_done) {
    StatusPacket s;
    while (got != wanted && pop_status(rx_, rx_size_, body_, s, refused)) {
      const int j = joint_of_id_[s.id];
      if (j < 0 || !(wanted & (1u << j)) || (got & (1u << j))) continue;
      if (s.params.size() != kStateLength) {
        if (s.processing_error() != StatusError::none) status_errors_.fetch_add(1, std::memory_order_relaxed);
        else bad_packets_.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      decode_state(j, s.params, s.error);
      got |= 1u << j;
      chain_done |= j == last;  // asked for in joint order
    }
    if (got == wanted || chain_done) break;
    const long n = port_.read_some(std::span<std::uint8_t>(rx_.data() + rx_size_, rx_.size() - rx_size_),
                                   std::min(deadline_ns, quiet_until));
    if (n < 0) {
      port_failed_ = true;
      break;
    }
    if (n == 0) break;
    rx_size_ += static_cast<std::size_t>(n);
    quiet_until = monotonic_ns() + reply_ns + kLatencyNs;
  }
  return got;
}

// Points Indirect Address 1..10 at the state block's items, if they do not already. They
// are writable only with torque off (the servo's torque is switched off for it if
// `torque_off` is false) and RAM: lost at every reboot.
bool DynamixelHal::write_indirect_addresses(int joint, std::int64_t deadline_ns, bool& torque_off) noexcept {
  std::array<std::uint8_t, 2 * kStateLength> want{}, have{};
  for (std::size_t k = 0; k < kStateLength; ++k) put16(want, 2 * k, kIndirectTargets[k]);
  if (read_register(joint, kAddrIndirectAddress1, want.size(), have, deadline_ns) && have == want) return true;
  const std::uint8_t off[1] = {0};
  if (!torque_off && !write_register(joint, kAddrTorqueEnable, off, deadline_ns)) return false;
  torque_off = true;
  return write_register(joint, kAddrIndirectAddress1, want, deadline_ns);
}

// ---- lifecycle --------------------------------------------------------------------------

bool DynamixelHal::on_configure() {
  port_.open(options_.port, options_.baud);  // throws with the reason
  port_failed_ = false;
  rx_size_ = 0;
  const auto name = [this](int j) {
    return std::string(model_->joints[j].name) + " (id " + std::to_string(options_.ids[j]) + ")";
  };
  // Who is there: a broadcast ping, each servo answering in id order after its return
  // delay (up to 508 µs at the factory's 250), then each missing one alone.
  std::uint32_t found = 0;
  std::array<std::uint16_t, kJointCount> model_numbers{};
  {
    const std::size_t n = build_ping(tx_, kBroadcastId);
    const std::int64_t deadline = monotonic_ns() + kJointCount * (status_size(3) * byte_ns() + 600'000) + 20 * kMs;
    if (!send(std::span<const std::uint8_t>(tx_.data(), n), deadline)) throw std::runtime_error(options_.port + ": cannot write");
    const auto count = [this](ParseResult r) {
      (r == ParseResult::bad_crc ? crc_errors_ : bad_packets_).fetch_add(1, std::memory_order_relaxed);
    };
    while (found != kAllJoints) {
      StatusPacket s;
      while (pop_status(rx_, rx_size_, body_, s, count)) {
        const int j = joint_of_id_[s.id];
        if (j >= 0 && s.params.size() == 3) found |= 1u << j, model_numbers[j] = get16(s.params, 0);
      }
      if (found == kAllJoints) break;
      const long r = port_.read_some(std::span<std::uint8_t>(rx_.data() + rx_size_, rx_.size() - rx_size_), deadline);
      if (r < 0) throw std::runtime_error(options_.port + ": read failed");
      if (r == 0) break;
      rx_size_ += static_cast<std::size_t>(r);
    }
  }
  for (int j = 0; j < kJointCount; ++j) {
    for (int attempt = 0; attempt < 2 && !(found & (1u << j)); ++attempt) {
      rx_size_ = 0;
      port_.flush_input();
      const std::size_t n = build_ping(tx_, static_cast<std::uint8_t>(options_.ids[j]));
      const std::int64_t deadline = monotonic_ns() + 5 * kMs;
      std::array<std::uint8_t, 3> info{};
      if (send(std::span<const std::uint8_t>(tx_.data(), n), deadline) &&
          receive_status(options_.ids[j], 3, deadline, info, nullptr))
        found |= 1u << j, model_numbers[j] = get16(info, 0);
    }
    if (!(found & (1u << j)))
      throw std::runtime_error("servo " + name(j) + " does not answer a ping on " + options_.port + " at " +
                               std::to_string(options_.baud) + " bit/s");
  }
  for (int j = 0; j < kJointCount; ++j)
    if (model_numbers[j] != kModelNumber)
      log::warn("dynamixel.model", {{"joint", model_->joints[j].name}, {"id", std::to_string(options_.ids[j])},
                                    {"model_number", std::to_string(model_numbers[j])},
                                    {"note", "not an XL430-W250 (1060): its control table is taken to be the same"}});

  // The EEPROM: written only where it differs (it wears), with that servo's torque off.
  const std::uint8_t return_delay = static_cast<std::uint8_t>(std::clamp(options_.return_delay_us / 2, 0, 254));
  int written = 0;
  for (int j = 0; j < kJointCount; ++j) {
    const std::int64_t deadline = monotonic_ns() + 50 * kMs;
    std::array<std::uint8_t, kAddrMinPosition + 4 - kAddrReturnDelay> eeprom{};
    std::array<std::uint8_t, 1> torque{}, watchdog{};
    if (!read_register(j, kAddrReturnDelay, eeprom.size(), eeprom, deadline) ||
        !read_register(j, kAddrTorqueEnable, 1, torque, deadline) ||
        !read_register(j, kAddrBusWatchdog, 1, watchdog, deadline))
      throw std::runtime_error("servo " + name(j) + ": cannot read its control table");
    const auto at = [&](std::uint16_t address) { return address - kAddrReturnDelay; };
    temperature_limit_[j] = eeprom[at(kAddrTemperatureLimit)];
    struct Want {
      std::uint16_t address;
      int size;
      std::uint32_t value;
    };
    const Want wants[] = {{kAddrReturnDelay, 1, return_delay},
                          {kAddrOperatingMode, 1, 3},
                          {kAddrMaxPosition, 4, max_ticks_[j]},
                          {kAddrMinPosition, 4, min_ticks_[j]}};
    bool torque_off = torque[0] == 0;
    for (const Want& w : wants) {
      std::uint32_t have = 0;
      for (int k = 0; k < w.size; ++k) have |= static_cast<std::uint32_t>(eeprom[at(w.address) + k]) << (8 * k);
      if (have == w.value) continue;
      std::uint8_t error = 0;
      if (!torque_off) {
        const std::uint8_t off[1] = {0};
        if (!write_register(j, kAddrTorqueEnable, off, deadline, &error))
          throw std::runtime_error("servo " + name(j) + ": cannot switch its torque off");
        torque_off = true;
      }
      std::array<std::uint8_t, 4> bytes{};
      put32(bytes, 0, w.value);
      if (!write_register(j, w.address, std::span<const std::uint8_t>(bytes.data(), w.size), deadline, &error))
        throw std::runtime_error("servo " + name(j) + ": EEPROM write of address " + std::to_string(w.address) +
                                 " refused: " + to_string(static_cast<StatusError>(error & 0x7F)));
      ++written;
    }
    if (!write_indirect_addresses(j, deadline, torque_off)) throw std::runtime_error("servo " + name(j) + ": cannot set its indirect addresses");
    if (watchdog[0] != 0) {  // a tripped (or armed) watchdog: cleared, armed again at activate
      const std::uint8_t zero[1] = {0};
      write_register(j, kAddrBusWatchdog, zero, deadline);
    }
    joints_[j] = JointState{};
  }
  // the tick's Sync Read, built once
  std::array<std::uint8_t, kJointCount> ids{};
  for (int j = 0; j < kJointCount; ++j) ids[j] = static_cast<std::uint8_t>(options_.ids[j]);
  sync_read_size_ = build_sync_read(sync_read_packet_, kStateAddress, kStateLength, ids);
  log::info("dynamixel.configured", {{"port", options_.port}, {"baud", std::to_string(options_.baud)},
                                     {"servos", std::to_string(kJointCount)}, {"eeprom_writes", std::to_string(written)},
                                     {"line", port_.note()}});
  return true;
}

bool DynamixelHal::on_activate() {
  if (!port_.is_open()) return false;
  std::uint32_t got = 0;
  for (int attempt = 0; attempt < 3 && got != kAllJoints; ++attempt)
    got |= sync_read_state(kAllJoints & ~got, monotonic_ns() + 20 * kMs, attempt == 0);
  if (got != kAllJoints) {
    for (int j = 0; j < kJointCount; ++j)
      if (!(got & (1u << j)))
        throw std::runtime_error(std::string("servo ") + model_->joints[j].name + " (id " + std::to_string(options_.ids[j]) +
                                 ") does not answer a Sync Read");
  }
  // Torque on where the servos are (goal = present), then the watchdog.
  std::array<std::uint32_t, kJointCount> goals{};
  for (int j = 0; j < kJointCount; ++j)
    goals[j] = static_cast<std::uint32_t>(std::clamp(std::round(units_to_ticks(j, joints_[j].position_units)),
                                                     static_cast<double>(min_ticks_[j]), static_cast<double>(max_ticks_[j])));
  if (!sync_write_goals(goals) || !sync_write_byte(kAddrTorqueEnable, 1) ||
      !sync_write_byte(kAddrBusWatchdog, watchdog_units()))
    throw std::runtime_error(options_.port + ": cannot write");
  torque_on_ = true;
  const std::int64_t now = monotonic_ns();
  for (int j = 0; j < kJointCount; ++j) {
    JointState& s = joints_[j];
    s.missed = 0;
    s.state = ServoState::ok;
    s.state_since_ns = now;
    s.hardware_read_ns = 0;
    s.watchdog_unarmed = false;
    torque_[j].store(true, std::memory_order_relaxed);
  }
  sequence_ = 0;
  activated_ns_ = now;
  read_ns_ = 0;
  return true;
}

bool DynamixelHal::on_deactivate() {
  if (!port_.is_open()) return true;
  if (options_.torque_off_at_stop) {
    sync_write_byte(kAddrTorqueEnable, 0);
    for (auto& t : torque_) t.store(false, std::memory_order_relaxed);
    torque_on_ = false;
  } else {
    sync_write_byte(kAddrBusWatchdog, 0);  // hold where the fallback left it
  }
  log::info("dynamixel.deactivated", {{"torque", options_.torque_off_at_stop ? "off" : "on (holding)"}});
  return true;
}

bool DynamixelHal::on_error() {
  port_.close();
  torque_on_ = false;
  return true;
}

// ---- the tick ---------------------------------------------------------------------------

void DynamixelHal::push_event(Event event) noexcept {
  const std::size_t head = event_head_.load(std::memory_order_relaxed);
  if (head - event_tail_.load(std::memory_order_acquire) >= kEventRing) {
    events_lost_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  events_[head % kEventRing] = event;
  event_head_.store(head + 1, std::memory_order_release);
}

// Alert bits, shutdowns, reboots: at most one extra transaction per tick, and only with
// a millisecond of the budget left.
void DynamixelHal::handle_alerts(std::int64_t now, std::int64_t deadline_ns) noexcept {
  const std::int64_t one_transaction = 30 * byte_ns() + kMs / 2;
  for (int k = 0; k < kJointCount; ++k) {
    if (monotonic_ns() + 2 * one_transaction > deadline_ns) return;
    const int j = (alert_cursor_ + k) % kJointCount;
    const std::int64_t at = monotonic_ns();  // deadlines from now: earlier servos took time
    JointState& s = joints_[j];
    const std::uint8_t id = static_cast<std::uint8_t>(options_.ids[j]);
    if (s.state == ServoState::rebooting) {
      // back on the bus: torque on again (the goal is the present position after a boot)
      if (s.missed == 0 && now - s.state_since_ns > 20 * kMs) {
        const std::uint8_t on[1] = {1};
        const std::uint8_t watchdog[1] = {watchdog_units()};
        std::uint8_t error = 0;
        bool torque_off = true;  // after a boot
        const bool ok = write_indirect_addresses(j, at + 2 * one_transaction, torque_off) &&
                        write_register(j, kAddrTorqueEnable, on, at + 3 * one_transaction, &error) &&
                        write_register(j, kAddrBusWatchdog, watchdog, at + 4 * one_transaction);
        if (ok) {
          s.state = ServoState::ok;
          s.state_since_ns = now;
          s.hardware_error = 0;
          hardware_error_[j].store(0, std::memory_order_relaxed);
          torque_[j].store(torque_on_, std::memory_order_relaxed);
          push_event({Event::torque_back, static_cast<std::uint8_t>(j), 0, 0});
        }
        alert_cursor_ = j + 1;
        return;
      }
      if (now - s.state_since_ns > static_cast<std::int64_t>(options_.reboot_timeout_s * 1e9)) {
        s.state = ServoState::ok;  // it stays missing: the missed-tick rule takes over
        push_event({Event::reboot_lost, static_cast<std::uint8_t>(j), 0, 0});
      }
      continue;
    }
    if (s.missed > 0) continue;
    if ((s.watchdog_tripped || s.watchdog_unarmed) && s.state == ServoState::ok) {
      // The watchdog stopped it (no packet for watchdog_ms: the loop held up, or the HAL
      // was down): it refuses goals until cleared. Cleared and armed again (only armed, if
      // it was not tripped but left unarmed).
      const std::uint8_t zero[1] = {0};
      const std::uint8_t watchdog[1] = {watchdog_units()};
      alert_cursor_ = j + 1;
      const bool tripped = s.watchdog_tripped;
      if ((!tripped || write_register(j, kAddrBusWatchdog, zero, at + one_transaction)) &&
          write_register(j, kAddrBusWatchdog, watchdog, at + 2 * one_transaction)) {
        s.watchdog_tripped = false;
        s.watchdog_unarmed = false;
        if (tripped) push_event({Event::watchdog_cleared, static_cast<std::uint8_t>(j), 0, 0});
      }
      continue;  // the next one too, while the budget lasts
    }
    const bool stale = s.hardware_read_ns == 0 || now - s.hardware_read_ns > 1000 * kMs;
    if (s.alert && (stale || (s.hardware_error == 0))) {
      std::array<std::uint8_t, 1> bits{};
      s.hardware_read_ns = now;
      alert_cursor_ = j + 1;
      if (!read_register(j, kAddrHardwareErrorStatus, 1, bits, at + one_transaction)) return;
      if (bits[0] != s.hardware_error && bits[0] != 0) {
        hardware_errors_.fetch_add(1, std::memory_order_relaxed);
        push_event({Event::hardware_error, static_cast<std::uint8_t>(j), bits[0], 0});
      }
      s.hardware_error = bits[0];
      hardware_error_[j].store(bits[0], std::memory_order_relaxed);
      if (bits[0] & kShutdownErrors) {
        s.state = ServoState::shutdown;
        s.state_since_ns = now;
        torque_[j].store(false, std::memory_order_relaxed);
      }
      return;
    }
    if (!s.alert && s.hardware_error != 0 && s.state == ServoState::ok) {
      s.hardware_error = 0;  // cleared (a condition that passed)
      hardware_error_[j].store(0, std::memory_order_relaxed);
    }
    if (s.state == ServoState::shutdown) {
      // An overload shutdown gets a reboot; an overheated servo one once it has cooled
      // 10 °C below its limit; electrical shock and encoder errors none (hardware).
      const bool overload = (s.hardware_error & kErrorOverload) != 0;
      const bool cooled = (s.hardware_error & kErrorOverheating) && s.temperature_c <= temperature_limit_[j] - 10.0;
      if ((s.hardware_error & (kErrorElectricalShock | kErrorMotorEncoder)) || !(overload || cooled)) continue;
      const int window = std::clamp(options_.max_reboots_per_minute, 0, 16);
      int recent = 0;
      for (int r = 0; r < std::min(s.reboot_count, window); ++r)
        recent += now - s.reboot_times[r] < 60'000 * kMs;
      if (recent >= window) {
        if (s.state_since_ns != 0) push_event({Event::reboot_refused, static_cast<std::uint8_t>(j), s.hardware_error,
                                               static_cast<std::uint8_t>(recent)});
        s.state_since_ns = 0;  // said once per shutdown
        continue;
      }
      rx_size_ = 0;
      port_.flush_input();
      const std::size_t n = build_reboot(tx_, id);
      alert_cursor_ = j + 1;
      if (!send(std::span<const std::uint8_t>(tx_.data(), n), at + one_transaction)) return;
      receive_status(id, 0, at + one_transaction, {}, nullptr);  // its status, before it goes
      if (window > 0) s.reboot_times[s.reboot_count % window] = now;
      ++s.reboot_count;
      s.state = ServoState::rebooting;
      s.state_since_ns = now;
      s.alert = false;
      reboots_.fetch_add(1, std::memory_order_relaxed);
      joint_reboots_[j].fetch_add(1, std::memory_order_relaxed);
      push_event({Event::reboot, static_cast<std::uint8_t>(j), s.hardware_error, static_cast<std::uint8_t>(recent + 1)});
      return;
    }
  }
}

Status DynamixelHal::read(Frame& frame) noexcept {
  const std::int64_t t0 = monotonic_ns();
  if (!port_.is_open() || port_failed_) return Status::error;
  const std::int64_t deadline = t0 + static_cast<std::int64_t>(options_.read_budget_us) * 1000;
  std::uint32_t got = 0;
  for (int attempt = 0; got != kAllJoints; ++attempt) {
    const std::uint32_t missing = kAllJoints & ~got;
    const int count = std::popcount(missing);
    const std::int64_t need = static_cast<std::int64_t>(20 + count * status_size(kStateLength)) * byte_ns() + kMs;
    if (attempt > 0) {
      if (monotonic_ns() + need > deadline) break;
      retries_.fetch_add(1, std::memory_order_relaxed);
    }
    got |= sync_read_state(missing, deadline, attempt == 0);
    if (port_failed_) return Status::error;
  }
  bool failed = false;
  const std::int64_t now = monotonic_ns();
  for (int j = 0; j < kJointCount; ++j) {
    JointState& s = joints_[j];
    if (got & (1u << j)) {
      if (s.missed >= options_.missed_ticks_error) push_event({Event::answering, static_cast<std::uint8_t>(j), 0, 0});
      s.missed = 0;
      continue;
    }
    ++s.missed;
    missed_.fetch_add(1, std::memory_order_relaxed);
    if (s.state == ServoState::rebooting) continue;  // booting: expected
    if (s.missed == options_.missed_ticks_error)
      push_event({Event::silent, static_cast<std::uint8_t>(j), 0, static_cast<std::uint8_t>(s.missed)});
    if (s.missed >= options_.missed_ticks_error) failed = true;
  }
  handle_alerts(now, deadline);

  frame.sequence = ++sequence_;
  frame.timestamp_ns = t0 - activated_ns_;
  for (int j = 0; j < kJointCount; ++j) {
    const JointState& s = joints_[j];
    JointReading& r = frame.joints[j];
    r.position_units = s.position_units;
    r.load = s.load;
    r.temperature_c = s.temperature_c;
    std::uint8_t e = 0;
    if (s.hardware_error & kErrorOverheating) e |= kJointOverheated;
    if (s.hardware_error & kErrorOverload) e |= kJointOverload;
    if (s.hardware_error & kErrorInputVoltage) e |= kJointInputVoltage;
    if (s.hardware_error & kErrorElectricalShock) e |= kJointElectricalShock;
    if (s.hardware_error & kErrorMotorEncoder) e |= kJointMotorEncoder;
    if (!(got & (1u << j))) e |= kJointNoReply;
    if (s.state != ServoState::ok || !torque_on_) e |= kJointTorqueOff;
    r.errors = e;
  }
  // The bus carries the servos only: IMU, foot switches, PSD and camera are not on it.
  frame.imu = ImuFrame{};
  frame.foot_count = 0;
  frame.psd_present = false;
  frame.camera_present = false;
  read_ns_ = monotonic_ns() - t0;
  if (failed) {
    record_bus_time(static_cast<double>(read_ns_) / 1e3);
    read_ns_ = 0;
    return Status::error;
  }
  return Status::ok;
}

Status DynamixelHal::write(const Command& command) noexcept {
  const std::int64_t t0 = monotonic_ns();
  if (!port_.is_open() || port_failed_) return Status::error;
  std::array<std::uint32_t, kJointCount> goals{};
  for (int j = 0; j < kJointCount; ++j) goals[j] = goal_ticks(j, command.targets[j]);
  bool ok = true;
  if (command.torque_enabled) {
    ok = sync_write_goals(goals);
    if (ok && !torque_on_) {
      ok = sync_write_byte(kAddrTorqueEnable, 1);
      torque_on_ = ok;
      for (int j = 0; j < kJointCount; ++j)
        torque_[j].store(joints_[j].state == ServoState::ok, std::memory_order_relaxed);
    }
  } else if (torque_on_) {
    ok = sync_write_byte(kAddrTorqueEnable, 0);
    torque_on_ = !ok;
    for (auto& t : torque_) t.store(false, std::memory_order_relaxed);
  }
  record_bus_time(static_cast<double>(read_ns_ + (monotonic_ns() - t0)) / 1e3);
  read_ns_ = 0;
  return ok ? Status::ok : Status::error;
}

void DynamixelHal::record_bus_time(double us) noexcept {
  const int b = std::clamp(static_cast<int>(us / kBucketUs), 0, kBuckets - 1);
  histogram_[b].fetch_add(1, std::memory_order_relaxed);
  atomic_add(bus_sum_us_, us);
  if (us > bus_max_us_.load(std::memory_order_relaxed)) bus_max_us_.store(us, std::memory_order_relaxed);
  ticks_.fetch_add(1, std::memory_order_relaxed);
}

// ---- off the tick -----------------------------------------------------------------------

BusStats DynamixelHal::bus_stats() const {
  BusStats s;
  s.port = options_.port;
  s.baud = options_.baud;
  s.ticks = ticks_.load();
  s.retries = retries_.load();
  s.missed_replies = missed_.load();
  s.crc_errors = crc_errors_.load();
  s.bad_packets = bad_packets_.load();
  s.status_errors = status_errors_.load();
  s.reboots = reboots_.load();
  s.hardware_errors = hardware_errors_.load();
  s.watchdog_trips = watchdog_trips_.load();
  s.sum_us = bus_sum_us_.load();
  s.max_us = bus_max_us_.load();
  std::array<std::uint32_t, kBuckets> counts{};
  std::uint64_t total = 0;
  for (int b = 0; b < kBuckets; ++b) total += counts[b] = histogram_[b].load(std::memory_order_relaxed);
  const auto quantile = [&](double q) {
    if (total == 0) return 0.0;
    const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
    std::uint64_t seen = 0;
    for (int b = 0; b < kBuckets; ++b) {
      seen += counts[b];
      if (seen >= rank) return std::min<double>((b + 1) * kBucketUs, s.max_us);  // the bucket's upper edge
    }
    return s.max_us;
  };
  s.p50_us = quantile(0.5);
  s.p99_us = quantile(0.99);
  s.bucket_bounds_us = {500, 1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000, 10000, 16000};
  s.bucket_counts.assign(s.bucket_bounds_us.size() + 1, 0);
  for (int b = 0; b < kBuckets; ++b) {
    const double upper = (b + 1) * kBucketUs;
    std::size_t k = 0;
    while (k < s.bucket_bounds_us.size() && upper > s.bucket_bounds_us[k]) ++k;
    s.bucket_counts[k] += counts[b];
  }
  for (int j = 0; j < kJointCount; ++j) {
    s.ids[j] = options_.ids[j];
    s.hardware_error[j] = hardware_error_[j].load();
    s.torque[j] = torque_[j].load();
    s.joint_reboots[j] = joint_reboots_[j].load();
    s.voltage_v[j] = voltage_[j].load();
  }
  return s;
}

void DynamixelHal::log_events() {
  while (true) {
    const std::size_t tail = event_tail_.load(std::memory_order_relaxed);
    if (tail == event_head_.load(std::memory_order_acquire)) break;
    const Event e = events_[tail % kEventRing];
    event_tail_.store(tail + 1, std::memory_order_release);
    const std::string joint = model_->joints[e.joint].name, id = std::to_string(options_.ids[e.joint]);
    switch (e.kind) {
      case Event::hardware_error:
        log::warn("bus.hardware_error", {{"joint", joint}, {"id", id}, {"status", hex(e.bits)}, {"errors", error_names(e.bits)},
                                         {"note", e.bits & kShutdownErrors ? "shutdown: torque off" : "alert"}});
        break;
      case Event::reboot:
        log::warn("bus.reboot", {{"joint", joint}, {"id", id}, {"reason", error_names(e.bits)},
                                 {"reboots_last_minute", std::to_string(e.count)},
                                 {"max_per_minute", std::to_string(options_.max_reboots_per_minute)}});
        break;
      case Event::torque_back:
        log::info("bus.torque_back", {{"joint", joint}, {"id", id}});
        break;
      case Event::reboot_refused:
        log::error("bus.reboot_refused", {{"joint", joint}, {"id", id}, {"errors", error_names(e.bits)},
                                          {"reboots_last_minute", std::to_string(e.count)},
                                          {"note", "the servo stays shut down (torque off)"}});
        break;
      case Event::silent:
        log::error("bus.servo_silent", {{"joint", joint}, {"id", id}, {"missed_ticks", std::to_string(e.count)},
                                        {"note", "HAL error: the loop holds its fallback and recovers"}});
        break;
      case Event::answering:
        log::info("bus.servo_answering", {{"joint", joint}, {"id", id}});
        break;
      case Event::watchdog_cleared:
        log::warn("bus.watchdog_cleared", {{"joint", joint}, {"id", id},
                                           {"note", "its bus watchdog had stopped it (no packet for watchdog_ms); armed again"}});
        break;
      case Event::reboot_lost:
        log::error("bus.reboot_lost", {{"joint", joint}, {"id", id},
                                       {"note", "not back on the bus after its reboot"}});
        break;
    }
  }
  if (const std::uint64_t lost = events_lost_.exchange(0)) log::warn("bus.events_lost", {{"count", std::to_string(lost)}});
  // Replies lost or refused and asked for again: one line per 5 s at most while it lasts.
  const std::int64_t now = monotonic_ns();
  if (now - logged_at_ns_ < 5000 * kMs) return;
  const std::uint64_t retries = retries_.load(), crc = crc_errors_.load(), missed = missed_.load(), bad = bad_packets_.load();
  if (retries != logged_retries_ || crc != logged_crc_ || missed != logged_missed_ || bad != logged_bad_) {
    log::warn("bus.degraded", {{"retries", "+" + std::to_string(retries - logged_retries_)},
                               {"crc_errors", "+" + std::to_string(crc - logged_crc_)},
                               {"bad_packets", "+" + std::to_string(bad - logged_bad_)},
                               {"missed_replies", "+" + std::to_string(missed - logged_missed_)},
                               {"since_s", logged_at_ns_ == 0 ? "start" : std::to_string((now - logged_at_ns_) / 1'000'000'000)}});
    logged_retries_ = retries, logged_crc_ = crc, logged_missed_ = missed, logged_bad_ = bad;
    logged_at_ns_ = now;
  }
}

}  // namespace regait::hal::dynamixel
