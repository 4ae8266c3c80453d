// libFuzzer target for the Protocol 2.0 packet parser (hal/dynamixel/protocol.hpp): any
// bytes, as a receive buffer is scanned (find_header, then parse_status / parse_packet
// from each header on). Beyond "no crash" (ASan, UBSan): a packet the parser accepts is
// rebuilt byte for byte from what it returned (the stuffing and CRC are canonical), and
// a status never claims more bytes than it was given. tests/fuzz/run.sh builds and runs it.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "hal/dynamixel/protocol.hpp"

using namespace regait::hal::dynamixel;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> body(kMaxPacketSize), rebuilt(kMaxPacketSize + 64);
  std::span<const std::uint8_t> rest(data, size);
  const int expect_id = size > 0 ? data[0] : kAnyId;
  while (!rest.empty()) {
    const std::size_t at = find_header(rest);
    if (at > rest.size()) std::abort();
    rest = rest.subspan(at);
    if (rest.empty()) break;
    Packet p;
    const ParseResult r = parse_packet(rest, body, p);
    if (r == ParseResult::ok) {
      if (p.size > rest.size()) std::abort();
      PacketWriter w(rebuilt);
      w.begin(p.id, p.instruction);
      w.add(p.params);
      const std::size_t n = w.finish();
      if (n != p.size) std::abort();
      for (std::size_t i = 0; i < n; ++i)
        if (rebuilt[i] != rest[i]) std::abort();
    }
    StatusPacket s;
    const ParseResult rs = parse_status(rest, body, s, expect_id, static_cast<int>(size % 32));
    if (rs == ParseResult::ok && (s.size > rest.size() || s.id != expect_id)) std::abort();
    StatusPacket any;
    parse_status(rest, body, any);
    if (r == ParseResult::incomplete) break;
    rest = rest.subspan(1);  // the next header after this one
  }
  return 0;
}
