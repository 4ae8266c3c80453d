// The push channel (web/stream_hub.hpp, web/stream_session.hpp) in process: the API
// server over a facade double whose live() numbers its frames, on loopback. A reader that
// reads nothing loses frames from its own queue and is closed at its write deadline,
// while a reader beside it gets every frame, in order, at the publishing rate.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "tests/web/api_test_util.hpp"
#include "tests/web/prometheus_format.hpp"
#include "web/api_server.hpp"
#include "web/null_facade.hpp"

namespace {

using namespace api_test;
using regait::web::ApiError;

// live(): {"n": 1, 2, 3, …, "pad": 64 kB}: at 100 frames a second a reader that reads
// nothing fills the kernel's socket buffers (megabytes on loopback) within a second.
class NumberedFacade : public regait::web::NullFacade {
 public:
  json genome(const std::string&) override { throw ApiError(404, "not_found", "none"); }
  json live() override { return {{"n", ++n_}, {"pad", std::string(64 * 1024, 'x')}}; }

 private:
  std::atomic<int> n_{0};
};

// The "n" of every complete frame in `text`, in order.
std::vector<int> numbers(const std::string& text) {
  std::vector<int> out;
  const std::string key = "event: frame\ndata: ";
  for (auto at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
    const auto start = at + key.size();
    const auto end = text.find("\n\n", start);
    if (end == std::string::npos) break;
    out.push_back(json::parse(text.substr(start, end - start))["n"].get<int>());
  }
  return out;
}

TEST(StreamHub, ASlowReaderLosesItsOwnFramesAndDelaysNoOther) {
  const fs::path dir = scratch("stream-hub");
  NumberedFacade facade;
  regait::web::ApiConfig config;
  config.port = 0;
  config.token_file = (dir / "api.token").string();
  config.stream_rate_hz = 100;
  config.stream_queue_frames = 4;
  config.request_timeout_s = 3;  // the write deadline of a frame
  regait::web::ApiServer server(facade, config, true);
  server.start();
  const int port = server.endpoint().port();
  const std::string request = "GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";

  // the slow one: a small receive buffer, and it never reads
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket slow(io);
  slow.open(boost::asio::ip::tcp::v4());
  slow.set_option(boost::asio::socket_base::receive_buffer_size(4096));
  slow.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)});
  boost::asio::write(slow, boost::asio::buffer(request));

  // the other reads for four seconds
  boost::asio::ip::tcp::socket reader(io);
  reader.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)});
  const timeval step{0, 100000};
  ::setsockopt(reader.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &step, sizeof step);
  boost::asio::write(reader, boost::asio::buffer(request));
  std::string text;
  const auto start = Clock::now();
  char buffer[65536];
  while (Clock::now() - start < 4s) {
    const ssize_t n = ::recv(reader.native_handle(), buffer, sizeof buffer, 0);
    if (n > 0) text.append(buffer, static_cast<std::size_t>(n));
    if (n == 0) break;
  }
  const std::vector<int> got = numbers(text);
  // 100 a second: at least 250 in four seconds on a loaded machine, every one in order
  EXPECT_GE(got.size(), 250u);
  for (std::size_t i = 1; i < got.size(); ++i) ASSERT_EQ(got[i], got[i - 1] + 1) << "a frame lost at " << i;

  // the slow reader's queue overflowed (its oldest frames dropped), and at its write
  // deadline it is closed
  EXPECT_TRUE(wait_for([&] {
    return parse_exposition(get(port, "/metrics").body).value("regait_stream_timeouts_total") >= 1;
  }, 20s));
  const Exposition e = parse_exposition(get(port, "/metrics").body);
  EXPECT_GT(e.value("regait_stream_frames_dropped_total"), 0);
  EXPECT_EQ(e.value("regait_stream_clients_accepted_total"), 2);
  server.stop();
  fs::remove_all(dir);
}

}  // namespace
