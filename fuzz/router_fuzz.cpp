// HTTP requests through the API's router (web/router.hpp): arbitrary bytes through
// Beast's request parser with the server's limits (web/http_session.cpp), up to four
// pipelined requests, each one parsed completely handed to Router::handle over a facade
// that does nothing. The router answers every request (no exception escapes it) with a
// status it documents (docs/api.md, "Errors"), and the answer serialises.
#include <boost/asio/buffer.hpp>
#include <boost/beast/core/error.hpp>
#include <boost/beast/http/error.hpp>
#include <boost/beast/http/parser.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/http/write.hpp>
#include <cstddef>
#include <cstdint>
#include <set>
#include <sstream>

#include "fuzz/fuzz_check.hpp"
#include "web/api_config.hpp"
#include "web/null_facade.hpp"
#include "web/router.hpp"

namespace {

using json = nlohmann::json;
namespace http = boost::beast::http;

// The token the seed corpus's mutating requests carry (fuzz/corpus/router/).
constexpr const char* kToken = "fuzz-token-0123456789abcdef";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static regait::web::NullFacade facade;  // the router, not the daemon, is fuzzed
  static regait::web::TokenStore token(kToken);
  static regait::web::Router router(facade, token);
  static const regait::web::ApiConfig limits;
  static const std::set<int> documented = {200, 201, 400, 401, 404, 405, 409, 413, 431, 500, 503};

  std::size_t offset = 0;
  for (int request = 0; request < 4 && offset < size; ++request) {
    http::request_parser<http::string_body> parser;
    parser.header_limit(static_cast<std::uint32_t>(limits.header_limit_bytes));
    parser.body_limit(limits.body_limit_bytes);
    parser.eager(true);
    boost::beast::error_code ec;
    // Every put gets all the bytes left; need_more then means they end mid-request.
    for (int step = 0; step < 1000 && !parser.is_done() && !ec; ++step) {
      const std::size_t used = parser.put(boost::asio::const_buffer(data + offset, size - offset), ec);
      offset += used;
      if (ec == http::error::need_more) {
        ec = {};
        parser.put_eof(ec);
        if (!ec && !parser.is_done()) return 0;
      } else if (!ec && used == 0 && !parser.is_done()) {
        return 0;
      }
    }
    if (ec || !parser.is_done()) return 0;  // what the session refuses or drops itself
    const regait::web::Response response = router.handle(parser.get());
    FUZZ_CHECK(documented.count(response.result_int()) == 1);
    FUZZ_CHECK(response.result_int() != 500);  // the null facade never fails: a 500 is the router's
    std::ostringstream wire;
    wire << response;
    FUZZ_CHECK(!wire.str().empty());
  }
  return 0;
}
