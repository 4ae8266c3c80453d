#include "hal/dynamixel/protocol.hpp"

namespace regait::hal::dynamixel {

namespace {

constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> table{};
  for (int i = 0; i < 256; ++i) {
    std::uint16_t crc = static_cast<std::uint16_t>(i << 8);
    for (int bit = 0; bit < 8; ++bit)
      crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x8005 : crc << 1);
    table[i] = crc;
  }
  return table;
}
constexpr std::array<std::uint16_t, 256> kCrcTable = make_crc_table();
static_assert(kCrcTable[1] == 0x8005 && kCrcTable[255] == 0x0202, "the e-Manual's CRC table");

constexpr std::uint8_t kHeader[4] = {0xFF, 0xFF, 0xFD, 0x00};

}  // namespace

const char* to_string(StatusError error) noexcept {
  switch (error) {
    case StatusError::none: return "none";
    case StatusError::result_fail: return "result_fail";
    case StatusError::instruction_error: return "instruction_error";
    case StatusError::crc_error: return "crc_error";
    case StatusError::data_range_error: return "data_range_error";
    case StatusError::data_length_error: return "data_length_error";
    case StatusError::data_limit_error: return "data_limit_error";
    case StatusError::access_error: return "access_error";
  }
  return "unknown_error";
}

const char* to_string(ParseResult result) noexcept {
  switch (result) {
    case ParseResult::ok: return "ok";
    case ParseResult::incomplete: return "incomplete";
    case ParseResult::bad_header: return "bad_header";
    case ParseResult::bad_id: return "bad_id";
    case ParseResult::bad_length: return "bad_length";
    case ParseResult::bad_crc: return "bad_crc";
    case ParseResult::bad_stuffing: return "bad_stuffing";
    case ParseResult::not_status: return "not_status";
    case ParseResult::wrong_id: return "wrong_id";
    case ParseResult::wrong_size: return "wrong_size";
  }
  return "?";
}

std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc) noexcept {
  for (const std::uint8_t b : bytes) {
    const int i = ((crc >> 8) ^ b) & 0xFF;
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrcTable[i]);
  }
  return crc;
}

// ---- PacketWriter -----------------------------------------------------------------------

void PacketWriter::put(std::uint8_t byte) noexcept {
  if (size_ >= out_.size() || size_ >= kMaxPacketSize) {
    overflow_ = true;
    return;
  }
  out_[size_++] = byte;
}

void PacketWriter::begin(std::uint8_t id, std::uint8_t instruction) noexcept {
  size_ = 0;
  overflow_ = false;
  body_count_ = 0;
  last1_ = last2_ = 0;
  for (const std::uint8_t b : kHeader) put(b);
  put(id);
  put(0);  // LEN, set by finish()
  put(0);
  add(instruction);
}

void PacketWriter::add(std::uint8_t byte) noexcept {
  put(byte);
  if (body_count_ >= 2 && last2_ == 0xFF && last1_ == 0xFF && byte == 0xFD) put(0xFD);
  last2_ = last1_;
  last1_ = byte;
  ++body_count_;
}

void PacketWriter::add16(std::uint16_t value) noexcept {
  add(static_cast<std::uint8_t>(value & 0xFF));
  add(static_cast<std::uint8_t>(value >> 8));
}

void PacketWriter::add32(std::uint32_t value) noexcept {
  for (int k = 0; k < 4; ++k) add(static_cast<std::uint8_t>((value >> (8 * k)) & 0xFF));
}

void PacketWriter::add(std::span<const std::uint8_t> bytes) noexcept {
  for (const std::uint8_t b : bytes) add(b);
}

std::size_t PacketWriter::finish() noexcept {
  if (overflow_ || size_ < kHeaderSize) return 0;
  const std::size_t length = size_ - kHeaderSize + 2;  // body as stuffed + CRC
  out_[5] = static_cast<std::uint8_t>(length & 0xFF);
  out_[6] = static_cast<std::uint8_t>(length >> 8);
  const std::uint16_t crc = crc16(out_.first(size_));
  put(static_cast<std::uint8_t>(crc & 0xFF));
  put(static_cast<std::uint8_t>(crc >> 8));
  return overflow_ ? 0 : size_;
}

// ---- builders ---------------------------------------------------------------------------

std::size_t build_ping(std::span<std::uint8_t> out, std::uint8_t id) noexcept {
  PacketWriter w(out);
  w.begin(id, instruction::ping);
  return w.finish();
}

std::size_t build_read(std::span<std::uint8_t> out, std::uint8_t id, std::uint16_t address,
                       std::uint16_t length) noexcept {
  PacketWriter w(out);
  w.begin(id, instruction::read);
  w.add16(address);
  w.add16(length);
  return w.finish();
}

std::size_t build_write(std::span<std::uint8_t> out, std::uint8_t id, std::uint16_t address,
                        std::span<const std::uint8_t> data) noexcept {
  PacketWriter w(out);
  w.begin(id, instruction::write);
  w.add16(address);
  w.add(data);
  return w.finish();
}

std::size_t build_reboot(std::span<std::uint8_t> out, std::uint8_t id) noexcept {
  PacketWriter w(out);
  w.begin(id, instruction::reboot);
  return w.finish();
}

std::size_t build_sync_read(std::span<std::uint8_t> out, std::uint16_t address, std::uint16_t length,
                            std::span<const std::uint8_t> ids) noexcept {
  PacketWriter w(out);
  w.begin(kBroadcastId, instruction::sync_read);
  w.add16(address);
  w.add16(length);
  w.add(ids);
  return w.finish();
}

std::size_t build_sync_write(std::span<std::uint8_t> out, std::uint16_t address, std::uint16_t length,
                             std::span<const std::uint8_t> ids, std::span<const std::uint8_t> data) noexcept {
  if (data.size() != ids.size() * length) return 0;
  PacketWriter w(out);
  w.begin(kBroadcastId, instruction::sync_write);
  w.add16(address);
  w.add16(length);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    w.add(ids[i]);
    w.add(data.subspan(i * length, length));
  }
  return w.finish();
}

std::size_t build_bulk_read(std::span<std::uint8_t> out, std::span<const BulkReadEntry> entries) noexcept {
  PacketWriter w(out);
  w.begin(kBroadcastId, instruction::bulk_read);
  for (const BulkReadEntry& e : entries) {
    w.add(e.id);
    w.add16(e.address);
    w.add16(e.length);
  }
  return w.finish();
}

std::size_t build_status(std::span<std::uint8_t> out, std::uint8_t id, std::uint8_t error,
                         std::span<const std::uint8_t> params) noexcept {
  PacketWriter w(out);
  w.begin(id, instruction::status);
  w.add(error);
  w.add(params);
  return w.finish();
}

// ---- parsing ----------------------------------------------------------------------------

std::size_t find_header(std::span<const std::uint8_t> bytes) noexcept {
  const std::size_t n = bytes.size();
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t k = 0;
    while (k < 4 && i + k < n && bytes[i + k] == kHeader[k]) ++k;
    if (k == 4 || i + k == n) return i;  // a whole header, or a partial one at the end
  }
  return n;
}

ParseResult parse_packet(std::span<const std::uint8_t> bytes, std::span<std::uint8_t> body, Packet& packet) noexcept {
  packet = Packet{};
  for (std::size_t k = 0; k < 4; ++k) {
    if (k >= bytes.size()) return ParseResult::incomplete;
    if (bytes[k] != kHeader[k]) return ParseResult::bad_header;
  }
  if (bytes.size() < kHeaderSize) return ParseResult::incomplete;
  const std::uint8_t id = bytes[4];
  if (id == 0xFD || id == 0xFF) return ParseResult::bad_id;
  const std::size_t length = get16(bytes, 5);
  if (length < 3 || kHeaderSize + length > kMaxPacketSize) return ParseResult::bad_length;
  const std::size_t total = kHeaderSize + length;
  if (bytes.size() < total) return ParseResult::incomplete;
  packet.size = total;
  const std::uint16_t crc = crc16(bytes.first(total - 2));
  if (crc != get16(bytes, total - 2)) return ParseResult::bad_crc;

  // Unstuff the body (instruction .. last parameter).
  const std::span<const std::uint8_t> stuffed = bytes.subspan(kHeaderSize, length - 2);
  std::size_t n = 0;
  for (std::size_t i = 0; i < stuffed.size(); ++i) {
    if (n >= body.size()) return ParseResult::bad_length;
    const std::uint8_t b = stuffed[i];
    body[n++] = b;
    if (n >= 3 && body[n - 3] == 0xFF && body[n - 2] == 0xFF && b == 0xFD) {
      // the sender inserted an FD here; anything else is a header inside the packet
      if (i + 1 >= stuffed.size() || stuffed[i + 1] != 0xFD) return ParseResult::bad_stuffing;
      ++i;
    }
  }
  packet.id = id;
  packet.instruction = body[0];
  packet.params = std::span<const std::uint8_t>(body.data() + 1, n - 1);
  return ParseResult::ok;
}

ParseResult parse_status(std::span<const std::uint8_t> bytes, std::span<std::uint8_t> body, StatusPacket& status,
                         int expect_id, int expect_params) noexcept {
  status = StatusPacket{};
  Packet p;
  const ParseResult r = parse_packet(bytes, body, p);
  status.size = p.size;
  if (r != ParseResult::ok) return r;
  if (p.instruction != instruction::status) return ParseResult::not_status;
  if (p.params.empty()) return ParseResult::bad_length;  // no error byte
  status.id = p.id;
  status.error = p.params[0];
  status.params = p.params.subspan(1);
  if (expect_id != kAnyId && p.id != expect_id) return ParseResult::wrong_id;
  if (expect_params != kAnySize && status.params.size() != static_cast<std::size_t>(expect_params))
    return ParseResult::wrong_size;
  return ParseResult::ok;
}

}  // namespace regait::hal::dynamixel
