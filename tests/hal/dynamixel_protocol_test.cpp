// The Protocol 2.0 codec byte for byte against the e-Manual's packet examples
// (../shared/HARDWARE-FACTS.md; the status packets from the e-Manual's protocol 2.0
// page), byte stuffing both ways, and every refusal of the parser.
#include "hal/dynamixel/protocol.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace {

using namespace regait::hal::dynamixel;
using Bytes = std::vector<std::uint8_t>;

template <typename F>
Bytes built(F&& build) {
  Bytes out(kMaxPacketSize);
  out.resize(build(std::span<std::uint8_t>(out)));
  return out;
}

TEST(DynamixelCrc, MatchesTheManualsVectors) {
  // CRC low byte first after each packet.
  const Bytes ping = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01};
  EXPECT_EQ(crc16(ping), 0x4E19);
  const Bytes read = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00};
  EXPECT_EQ(crc16(read), 0x151D);
  // continuing a CRC over a split buffer gives the same
  EXPECT_EQ(crc16(std::span(read).subspan(5), crc16(std::span(read).first(5))), 0x151D);
}

TEST(DynamixelBuild, InstructionPacketsAreTheManualsExamples) {
  EXPECT_EQ(built([](auto o) { return build_ping(o, 1); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E}));
  EXPECT_EQ(built([](auto o) { return build_ping(o, kBroadcastId); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x03, 0x00, 0x01, 0x31, 0x42}));
  EXPECT_EQ(built([](auto o) { return build_read(o, 1, 132, 4); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15}));
  const Bytes goal = {0x00, 0x02, 0x00, 0x00};  // 512
  EXPECT_EQ(built([&](auto o) { return build_write(o, 1, 116, goal); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03, 0x74, 0x00, 0x00, 0x02, 0x00, 0x00, 0xCA, 0x89}));
  EXPECT_EQ(built([](auto o) { return build_reboot(o, 1); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x08, 0x2F, 0x4E}));
  const Bytes ids = {1, 2};
  EXPECT_EQ(built([&](auto o) { return build_sync_read(o, 132, 4, ids); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02, 0xCE, 0xFA}));
  const Bytes goals = {0x96, 0x00, 0x00, 0x00, 0xAA, 0x00, 0x00, 0x00};  // 150, 170
  EXPECT_EQ(built([&](auto o) { return build_sync_write(o, 116, 4, ids, goals); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00,
                   0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00, 0x82, 0x87}));
  const BulkReadEntry entries[] = {{1, 144, 2}, {2, 146, 1}};
  EXPECT_EQ(built([&](auto o) { return build_bulk_read(o, entries); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x0D, 0x00, 0x92, 0x01, 0x90, 0x00, 0x02, 0x00, 0x02, 0x92,
                   0x00, 0x01, 0x00, 0x1A, 0x05}));
}

TEST(DynamixelBuild, StatusPacketsAreTheManualsExamples) {
  const Bytes ping_reply = {0x06, 0x04, 0x26};  // model 1030, firmware 38
  EXPECT_EQ(built([&](auto o) { return build_status(o, 1, 0, ping_reply); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D}));
  EXPECT_EQ(built([&](auto o) { return build_status(o, 2, 0, ping_reply); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x6F, 0x6D}));
  const Bytes position = {0xA6, 0x00, 0x00, 0x00};
  EXPECT_EQ(built([&](auto o) { return build_status(o, 1, 0, position); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0}));
  EXPECT_EQ(built([&](auto o) { return build_status(o, 1, 0, {}); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C}));
  const Bytes voltage = {0x77, 0x00};
  EXPECT_EQ(built([&](auto o) { return build_status(o, 1, 0, voltage); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x06, 0x00, 0x55, 0x00, 0x77, 0x00, 0xC3, 0x69}));
  const Bytes temperature = {0x24};
  EXPECT_EQ(built([&](auto o) { return build_status(o, 2, 0, temperature); }),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x05, 0x00, 0x55, 0x00, 0x24, 0x8B, 0xA9}));
}

TEST(DynamixelParse, ReadsTheManualsStatusPackets) {
  Bytes body(kMaxPacketSize);
  const Bytes reply = {0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x08, 0x00, 0x55, 0x00, 0x1F, 0x08, 0x00, 0x00, 0xBA, 0xBE};
  StatusPacket s;
  ASSERT_EQ(parse_status(reply, body, s, 2, 4), ParseResult::ok);
  EXPECT_EQ(s.id, 2);
  EXPECT_EQ(s.error, 0);
  EXPECT_FALSE(s.alert());
  EXPECT_EQ(get32(s.params, 0), 2079u);
  EXPECT_EQ(s.size, reply.size());

  // an instruction packet parses as a packet, not as a status
  const Bytes sync_read = {0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02, 0xCE, 0xFA};
  Packet p;
  ASSERT_EQ(parse_packet(sync_read, body, p), ParseResult::ok);
  EXPECT_EQ(p.id, kBroadcastId);
  EXPECT_EQ(p.instruction, instruction::sync_read);
  EXPECT_EQ(Bytes(p.params.begin(), p.params.end()), (Bytes{0x84, 0x00, 0x04, 0x00, 0x01, 0x02}));
  EXPECT_EQ(parse_status(sync_read, body, s), ParseResult::not_status);
}

TEST(DynamixelStuffing, InsertsAnFdAfterEveryHeaderPatternAndRemovesItAgain) {
  // Writing FF FF FD 00 to an address: the body holds FF FF FD, so an FD follows it.
  const Bytes data = {0xFF, 0xFF, 0xFD, 0x00};
  const Bytes p = built([&](auto o) { return build_write(o, 1, 116, data); });
  const Bytes expected_body = {0x03, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00};
  ASSERT_EQ(p.size(), kHeaderSize + expected_body.size() + 2);
  EXPECT_EQ(Bytes(p.begin() + kHeaderSize, p.end() - 2), expected_body);
  EXPECT_EQ(get16(p, 5), expected_body.size() + 2) << "LEN counts the stuffed byte";
  EXPECT_EQ(crc16(std::span(p).first(p.size() - 2)), get16(p, p.size() - 2)) << "CRC over the stuffed packet";
  Bytes body(kMaxPacketSize);
  Packet back;
  ASSERT_EQ(parse_packet(p, body, back), ParseResult::ok);
  EXPECT_EQ(Bytes(back.params.begin(), back.params.end()), (Bytes{0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00}));

  // Stuffed bytes are not themselves part of a new pattern; FF FF FD FD stays as sent.
  const Bytes tricky = {0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD};
  const Bytes q = built([&](auto o) { return build_status(o, 7, 0, tricky); });
  StatusPacket s;
  ASSERT_EQ(parse_status(q, body, s, 7, static_cast<int>(tricky.size())), ParseResult::ok);
  EXPECT_EQ(Bytes(s.params.begin(), s.params.end()), tricky);
  EXPECT_EQ(q.size(), status_size(tricky.size()) + 3) << "three patterns, three stuffed bytes";
}

TEST(DynamixelStuffing, RandomBodiesRoundTrip) {
  std::mt19937 rng(14);
  std::uniform_int_distribution<int> pick(0, 3);
  const std::uint8_t alphabet[] = {0xFF, 0xFD, 0x00, 0x55};  // rich in patterns
  Bytes body(kMaxPacketSize);
  for (int n = 0; n < 20000; ++n) {
    Bytes params(rng() % 60);
    for (auto& b : params) b = alphabet[pick(rng)];
    const Bytes p = built([&](auto o) { return build_status(o, 3, 0x80, params); });
    ASSERT_FALSE(p.empty());
    StatusPacket s;
    ASSERT_EQ(parse_status(p, body, s, 3, static_cast<int>(params.size())), ParseResult::ok);
    ASSERT_EQ(Bytes(s.params.begin(), s.params.end()), params);
    ASSERT_TRUE(s.alert());
  }
}

TEST(DynamixelParse, RefusesAWrongCrc) {
  Bytes body(kMaxPacketSize);
  Bytes reply = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
  StatusPacket s;
  ASSERT_EQ(parse_status(reply, body, s), ParseResult::ok);
  for (std::size_t i = 4; i < reply.size(); ++i) {  // any byte after the header, the CRC included
    if (i == 5 || i == 6) continue;                 // LEN: see RefusesWrongLengths
    Bytes bad = reply;
    bad[i] ^= 0x10;
    EXPECT_EQ(parse_status(bad, body, s), ParseResult::bad_crc) << "byte " << i;
    EXPECT_EQ(s.size, reply.size()) << "the caller can skip the whole packet";
  }
}

TEST(DynamixelParse, RefusesWrongLengths) {
  Bytes body(kMaxPacketSize);
  StatusPacket s;
  // LEN below the minimum (instruction + CRC)
  Bytes tiny = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x02, 0x00, 0x55, 0x00};
  EXPECT_EQ(parse_status(tiny, body, s), ParseResult::bad_length);
  // a status packet without its error byte (LEN 3, CRC right)
  Bytes no_error = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x55, 0, 0};
  put16(no_error, 8, crc16(std::span(no_error).first(8)));
  EXPECT_EQ(parse_status(no_error, body, s), ParseResult::bad_length);
  // LEN larger than any packet we accept: refused at once, not waited for
  Bytes huge = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0xFF, 0x55};
  EXPECT_EQ(parse_status(huge, body, s), ParseResult::bad_length);
  // a LEN that says more than was sent: incomplete (the caller's timeout ends the wait)
  Bytes longer = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
  EXPECT_EQ(parse_status(longer, body, s), ParseResult::incomplete);
  // a LEN that says less: the CRC is read from parameter bytes and does not match
  Bytes shorter = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
  EXPECT_EQ(parse_status(shorter, body, s), ParseResult::bad_crc);
  // well formed, but not the number of parameters asked for
  const Bytes reply = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
  EXPECT_EQ(parse_status(reply, body, s, 1, 2), ParseResult::wrong_size);
  EXPECT_EQ(parse_status(reply, body, s, 1, 4), ParseResult::ok);
  // a body buffer too small for the packet
  Bytes small(3);
  EXPECT_EQ(parse_status(reply, small, s), ParseResult::bad_length);
}

TEST(DynamixelParse, RefusesAWrongIdAndReservedIds) {
  Bytes body(kMaxPacketSize);
  StatusPacket s;
  const Bytes reply = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C};
  EXPECT_EQ(parse_status(reply, body, s, 2), ParseResult::wrong_id);
  EXPECT_EQ(s.id, 1) << "the id that did answer";
  EXPECT_EQ(parse_status(reply, body, s, 1), ParseResult::ok);
  for (const std::uint8_t reserved : {std::uint8_t{0xFD}, std::uint8_t{0xFF}}) {
    Bytes bad = reply;
    bad[4] = reserved;
    put16(bad, bad.size() - 2, crc16(std::span(bad).first(bad.size() - 2)));
    EXPECT_EQ(parse_status(bad, body, s), ParseResult::bad_id);
  }
}

TEST(DynamixelParse, RefusesStuffingErrors) {
  Bytes body(kMaxPacketSize);
  StatusPacket s;
  // A body holding FF FF FD without the stuffed FD after it (CRC right): a header inside
  // the packet, which a real sender never produces.
  Bytes bad = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xFF, 0xFF, 0xFD, 0x00, 0, 0};
  put16(bad, bad.size() - 2, crc16(std::span(bad).first(bad.size() - 2)));
  EXPECT_EQ(parse_status(bad, body, s), ParseResult::bad_stuffing);
  // FF FF FD as the body's last bytes, the stuffed FD missing before the CRC
  Bytes at_end = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0xFF, 0xFF, 0xFD, 0, 0};
  put16(at_end, at_end.size() - 2, crc16(std::span(at_end).first(at_end.size() - 2)));
  EXPECT_EQ(parse_status(at_end, body, s), ParseResult::bad_stuffing);
  // the same stuffed properly parses
  Bytes good = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0, 0};
  put16(good, good.size() - 2, crc16(std::span(good).first(good.size() - 2)));
  ASSERT_EQ(parse_status(good, body, s, 1, 3), ParseResult::ok);
  EXPECT_EQ(Bytes(s.params.begin(), s.params.end()), (Bytes{0xFF, 0xFF, 0xFD}));
}

TEST(DynamixelParse, ReportsTheErrorByteAndTheAlertBit) {
  Bytes body(kMaxPacketSize);
  StatusPacket s;
  const Bytes alert = built([](auto o) { return build_status(o, 5, kAlertBit, {}); });
  ASSERT_EQ(parse_status(alert, body, s, 5, 0), ParseResult::ok) << "an error byte is the caller's to judge";
  EXPECT_TRUE(s.alert());
  EXPECT_EQ(s.processing_error(), StatusError::none);
  const Bytes access = built([](auto o) {
    return build_status(o, 5, kAlertBit | static_cast<std::uint8_t>(StatusError::access_error), {});
  });
  ASSERT_EQ(parse_status(access, body, s, 5, 0), ParseResult::ok);
  EXPECT_TRUE(s.alert());
  EXPECT_EQ(s.processing_error(), StatusError::access_error);
  EXPECT_STREQ(to_string(s.processing_error()), "access_error");
  const Bytes range = built([](auto o) { return build_status(o, 5, 4, {}); });
  ASSERT_EQ(parse_status(range, body, s, 5, 0), ParseResult::ok);
  EXPECT_FALSE(s.alert());
  EXPECT_EQ(s.processing_error(), StatusError::data_range_error);
}

TEST(DynamixelParse, WaitsForMoreBytesAndRefusesBadHeaders) {
  Bytes body(kMaxPacketSize);
  StatusPacket s;
  const Bytes reply = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
  for (std::size_t n = 0; n < reply.size(); ++n)
    EXPECT_EQ(parse_status(std::span(reply).first(n), body, s), ParseResult::incomplete) << n << " bytes";
  EXPECT_EQ(parse_status(Bytes{0xFF, 0xFE}, body, s), ParseResult::bad_header);
  EXPECT_EQ(parse_status(Bytes{0xFF, 0xFF, 0xFD, 0xFD}, body, s), ParseResult::bad_header);
}

TEST(DynamixelParse, FindsTheNextHeaderPastGarbage) {
  const Bytes garbage = {0x00, 0xFF, 0x12, 0xFF, 0xFF, 0xFD, 0x00, 0x01};
  EXPECT_EQ(find_header(garbage), 3u);
  EXPECT_EQ(find_header(Bytes{0x01, 0x02, 0xFF}), 2u) << "a partial header at the end is kept";
  EXPECT_EQ(find_header(Bytes{0x01, 0x02, 0xFF, 0xFF, 0xFD}), 2u);
  EXPECT_EQ(find_header(Bytes{0x01, 0x02, 0x03}), 3u);
  EXPECT_EQ(find_header(Bytes{}), 0u);
  EXPECT_EQ(find_header(Bytes{0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD, 0x00}), 4u) << "a stuffed pattern is no header";
}

TEST(DynamixelBuild, RefusesWhatDoesNotFit) {
  std::array<std::uint8_t, 9> small{};
  EXPECT_EQ(build_ping(small, 1), 0u);
  std::array<std::uint8_t, 10> exact{};
  EXPECT_EQ(build_ping(exact, 1), 10u);
  const Bytes ids = {1, 2, 3};
  const Bytes data(5);  // not 3 * 4
  Bytes out(kMaxPacketSize);
  EXPECT_EQ(build_sync_write(out, 116, 4, ids, data), 0u);
}

// Mutated packets never crash the parser and every verdict is one of its results; the
// long run (10 million executions) is the libFuzzer target fuzz/dynamixel_packet_fuzz.cpp.
TEST(DynamixelParse, SurvivesMutatedPackets) {
  std::mt19937 rng(1);
  Bytes body(kMaxPacketSize);
  const Bytes seed = built([](auto o) {
    const std::uint8_t p[] = {0xFF, 0xFF, 0xFD, 0x10, 0x20};
    return build_status(o, 9, 0, p);
  });
  for (int n = 0; n < 200000; ++n) {
    Bytes m = seed;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      switch (rng() % 3) {
        case 0: m[rng() % m.size()] = static_cast<std::uint8_t>(rng()); break;
        case 1: m.insert(m.begin() + static_cast<long>(rng() % (m.size() + 1)), static_cast<std::uint8_t>(rng())); break;
        default: if (m.size() > 1) m.erase(m.begin() + static_cast<long>(rng() % m.size()));
      }
    }
    StatusPacket s;
    const ParseResult r = parse_status(m, body, s, 9, 5);
    if (r == ParseResult::ok) {
      ASSERT_LE(s.size, m.size());
    }
  }
}

}  // namespace
