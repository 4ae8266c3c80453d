// libFuzzer target for the Protocol 2.0 packet parser (hal/dynamixel/protocol.hpp): any
// bytes, as a receive buffer is scanned (find_header, then parse_status / parse_packet
// from each header on). Beyond "no crash" (ASan, UBSan): a packet the parser accepts is
// rebuilt byte for byte from what it returned (the stuffing and CRC are canonical), and
// a status never claims more bytes than it was given. `fuzz/run.sh dynamixel_packet`.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz/fuzz_check.hpp"
#include "hal/dynamixel/protocol.hpp"

using namespace regait::hal::dynamixel;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> body(kMaxPacketSize), rebuilt(kMaxPacketSize + 64);
  std::span<const std::uint8_t> rest(data, size);
  const int expect_id = size > 0 ? data[0] : kAnyId;
  while (!rest.empty()) {
    const std::size_t at = find_header(rest);
    FUZZ_CHECK(at <= rest.size());
    rest = rest.subspan(at);
    if (rest.empty()) break;
    Packet p;
    const ParseResult r = parse_packet(rest, body, p);
    if (r == ParseResult::ok) {
      FUZZ_CHECK(p.size <= rest.size());
      PacketWriter w(rebuilt);
      w.begin(p.id, p.instruction);
      w.add(p.params);
      const std::size_t n = w.finish();
      FUZZ_CHECK(n == p.size);
      for (std::size_t i = 0; i < n; ++i) FUZZ_CHECK(rebuilt[i] == rest[i]);
    }
    StatusPacket s;
    const ParseResult rs = parse_status(rest, body, s, expect_id, static_cast<int>(size % 32));
    if (rs == ParseResult::ok) FUZZ_CHECK(s.size <= rest.size() && s.id == expect_id);
    StatusPacket any;
    parse_status(rest, body, any);
    if (r == ParseResult::incomplete) break;
    rest = rest.subspan(1);  // the next header after this one
  }
  return 0;
}
