// Dynamixel Protocol 2.0: the packet codec, and the only code the backend
// (hal/dynamixel/dynamixel_hal.hpp) and the bus emulator (hal/dynamixel/emulator.hpp) share.
// Facts: ../shared/HARDWARE-FACTS.md and the ROBOTIS e-Manual's protocol 2.0 page.
//
//   instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | params      | CRC_L CRC_H
//   status:      FF FF FD 00 | ID | LEN_L LEN_H | 55   | ERR | params | CRC_L CRC_H
//
// LEN counts instruction, parameters (stuffed) and CRC. Byte stuffing: after every
// FF FF FD in the body (instruction .. last parameter) an FD is inserted; the CRC
// (CRC-16, polynomial 0x8005, initial 0, not reflected, table-driven) covers the packet
// as sent, stuffing included.
//
// Everything here works on caller-owned buffers: no allocation, no exceptions, so the
// backend's tick can use it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace regait::hal::dynamixel {

inline constexpr std::uint8_t kBroadcastId = 0xFE;
inline constexpr std::uint8_t kMaxId = 252;
inline constexpr std::size_t kHeaderSize = 7;       // FF FF FD 00 ID LEN_L LEN_H
inline constexpr std::size_t kMaxPacketSize = 1024; // ours; a packet longer than this is refused

namespace instruction {
inline constexpr std::uint8_t ping = 0x01;
inline constexpr std::uint8_t read = 0x02;
inline constexpr std::uint8_t write = 0x03;
inline constexpr std::uint8_t reg_write = 0x04;
inline constexpr std::uint8_t action = 0x05;
inline constexpr std::uint8_t factory_reset = 0x06;
inline constexpr std::uint8_t reboot = 0x08;
inline constexpr std::uint8_t clear = 0x10;
inline constexpr std::uint8_t status = 0x55;
inline constexpr std::uint8_t sync_read = 0x82;
inline constexpr std::uint8_t sync_write = 0x83;
inline constexpr std::uint8_t bulk_read = 0x92;
inline constexpr std::uint8_t bulk_write = 0x93;
}  // namespace instruction

// The status packet's error byte: bit 7 Alert (read Hardware Error Status), bits 0..6 the
// processing error of the instruction.
inline constexpr std::uint8_t kAlertBit = 0x80;
enum class StatusError : std::uint8_t {
  none = 0,
  result_fail = 1,
  instruction_error = 2,
  crc_error = 3,
  data_range_error = 4,
  data_length_error = 5,
  data_limit_error = 6,
  access_error = 7,
};
const char* to_string(StatusError error) noexcept;

// CRC-16 of the e-Manual (polynomial 0x8005, MSB first), continuing from `crc`.
std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0) noexcept;

// ---- writing packets ------------------------------------------------------------------

// Writes one packet into `out`, stuffing its body and computing LEN and CRC as it goes.
// Either begin() .. add() .. finish(), or a builder below. A packet that does not fit
// `out` (or kMaxPacketSize) makes finish() return 0.
class PacketWriter {
 public:
  explicit PacketWriter(std::span<std::uint8_t> out) noexcept : out_(out) {}
  // An instruction packet (or, with instruction::status, the start of a status packet).
  void begin(std::uint8_t id, std::uint8_t instruction) noexcept;
  void add(std::uint8_t byte) noexcept;
  void add16(std::uint16_t value) noexcept;  // little-endian
  void add32(std::uint32_t value) noexcept;
  void add(std::span<const std::uint8_t> bytes) noexcept;
  // The packet's size in bytes, or 0 if it overflowed.
  std::size_t finish() noexcept;

 private:
  void put(std::uint8_t byte) noexcept;
  std::span<std::uint8_t> out_;
  std::size_t size_ = 0;
  bool overflow_ = false;
  std::uint8_t last1_ = 0, last2_ = 0;  // the body's last two bytes before stuffing
  std::size_t body_count_ = 0;
};

// Builders of instruction packets; each returns the packet's size (0: `out` too small).
std::size_t build_ping(std::span<std::uint8_t> out, std::uint8_t id) noexcept;
std::size_t build_read(std::span<std::uint8_t> out, std::uint8_t id, std::uint16_t address,
                       std::uint16_t length) noexcept;
std::size_t build_write(std::span<std::uint8_t> out, std::uint8_t id, std::uint16_t address,
                        std::span<const std::uint8_t> data) noexcept;
std::size_t build_reboot(std::span<std::uint8_t> out, std::uint8_t id) noexcept;
std::size_t build_sync_read(std::span<std::uint8_t> out, std::uint16_t address, std::uint16_t length,
                            std::span<const std::uint8_t> ids) noexcept;
// `data`: ids.size() * length bytes, each id's in turn.
std::size_t build_sync_write(std::span<std::uint8_t> out, std::uint16_t address, std::uint16_t length,
                             std::span<const std::uint8_t> ids, std::span<const std::uint8_t> data) noexcept;
struct BulkReadEntry {
  std::uint8_t id = 0;
  std::uint16_t address = 0;
  std::uint16_t length = 0;
};
std::size_t build_bulk_read(std::span<std::uint8_t> out, std::span<const BulkReadEntry> entries) noexcept;
// A status packet (the emulator's side).
std::size_t build_status(std::span<std::uint8_t> out, std::uint8_t id, std::uint8_t error,
                         std::span<const std::uint8_t> params) noexcept;

// ---- reading packets ------------------------------------------------------------------

enum class ParseResult {
  ok,
  incomplete,      // a packet may start here: more bytes needed
  bad_header,      // the bytes do not start with FF FF FD 00
  bad_id,          // 0xFD / 0xFF as packet id
  bad_length,      // LEN too small for the packet kind, or over kMaxPacketSize
  bad_crc,
  bad_stuffing,    // FF FF FD inside the body not followed by the stuffed FD
  not_status,      // parse_status: the instruction byte is not 0x55
  wrong_id,        // parse_status: not the id expected
  wrong_size,      // parse_status: not the number of parameters expected
};
const char* to_string(ParseResult result) noexcept;

// Where the next header (FF FF FD 00) begins in `bytes`: its offset; the offset of a
// partial header at the end (FF, FF FF, FF FF FD) if there is one; else bytes.size().
// Garbage before it is to be dropped.
std::size_t find_header(std::span<const std::uint8_t> bytes) noexcept;

// A packet as received: its body unstuffed into the caller's buffer.
struct Packet {
  std::uint8_t id = 0;
  std::uint8_t instruction = 0;
  std::span<const std::uint8_t> params;  // unstuffed, into the `body` buffer given to parse
  std::size_t size = 0;                  // bytes of the packet as received (stuffing included)
};

// Parses the packet at the start of `bytes` (which must begin with a header). `body`
// receives the unstuffed parameters (kMaxPacketSize bytes always suffice). The CRC is
// checked before the stuffing, as the e-Manual orders it. `packet.size` is set whenever
// LEN could be read (also for bad_crc / bad_stuffing: the bytes to skip).
ParseResult parse_packet(std::span<const std::uint8_t> bytes, std::span<std::uint8_t> body, Packet& packet) noexcept;

struct StatusPacket {
  std::uint8_t id = 0;
  std::uint8_t error = 0;                // the raw error byte
  std::span<const std::uint8_t> params;  // after the error byte
  std::size_t size = 0;
  bool alert() const noexcept { return (error & kAlertBit) != 0; }
  StatusError processing_error() const noexcept { return static_cast<StatusError>(error & 0x7F); }
};

inline constexpr int kAnyId = -1;
inline constexpr int kAnySize = -1;
// A status packet from `expect_id` (kAnyId: any) with `expect_params` parameters after
// the error byte (kAnySize: any). A status whose error byte reports a processing error
// is still `ok`: the caller judges status.error.
ParseResult parse_status(std::span<const std::uint8_t> bytes, std::span<std::uint8_t> body, StatusPacket& status,
                         int expect_id = kAnyId, int expect_params = kAnySize) noexcept;

// Little-endian field access.
inline std::uint16_t get16(std::span<const std::uint8_t> b, std::size_t at) noexcept {
  return static_cast<std::uint16_t>(b[at] | (b[at + 1] << 8));
}
inline std::uint32_t get32(std::span<const std::uint8_t> b, std::size_t at) noexcept {
  return static_cast<std::uint32_t>(b[at]) | (static_cast<std::uint32_t>(b[at + 1]) << 8) |
         (static_cast<std::uint32_t>(b[at + 2]) << 16) | (static_cast<std::uint32_t>(b[at + 3]) << 24);
}
inline void put16(std::span<std::uint8_t> b, std::size_t at, std::uint16_t v) noexcept {
  b[at] = static_cast<std::uint8_t>(v & 0xFF);
  b[at + 1] = static_cast<std::uint8_t>(v >> 8);
}
inline void put32(std::span<std::uint8_t> b, std::size_t at, std::uint32_t v) noexcept {
  for (int k = 0; k < 4; ++k) b[at + k] = static_cast<std::uint8_t>((v >> (8 * k)) & 0xFF);
}

// Bytes on the wire of a status packet with `params` parameters (no stuffing).
constexpr std::size_t status_size(std::size_t params) noexcept { return kHeaderSize + 4 + params; }

}  // namespace regait::hal::dynamixel
