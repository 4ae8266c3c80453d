// The router (web/router.hpp) in process over a facade double: regression tests for what
// fuzz/router_fuzz.cpp found. Bytes that are not UTF-8 in a request (the path, a decoded
// %ff, a value the facade quotes back in its error) made nlohmann's dump throw
// type_error 316 from inside Router::handle's catch; it escaped the HTTP thread and one
// unauthenticated GET terminated the daemon. A number too large for a double in a JSON
// body was answered 500.
#include <gtest/gtest.h>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/asio/buffer.hpp>
#include <boost/beast/http/parser.hpp>
#pragma GCC diagnostic pop
#include <nlohmann/json.hpp>

#include "web/null_facade.hpp"
#include "web/router.hpp"

namespace {

using json = nlohmann::json;
namespace http = boost::beast::http;
using regait::web::ApiError;

constexpr const char* kToken = "router-test-token-0123456789";

// Answers with an empty object, or quotes a genome id back as the daemon's facade does.
class Facade : public regait::web::NullFacade {
 public:
  json genomes(const std::string& faults, int) override { return {{"faults", faults}, {"genomes", json::array()}}; }
  json genome(const std::string& id) override { throw ApiError(404, "not_found", "no genome '" + id + "'"); }
};

struct Fixture {
  Facade facade;
  regait::web::TokenStore token{kToken};
  regait::web::Router router{facade, token};

  // Parses `raw` as the server does and hands it to the router.
  regait::web::Response handle(const std::string& raw) {
    http::request_parser<http::string_body> parser;
    parser.eager(true);
    boost::beast::error_code ec;
    parser.put(boost::asio::buffer(raw), ec);
    if (!ec && !parser.is_done()) parser.put_eof(ec);
    EXPECT_FALSE(ec) << ec.message();
    EXPECT_TRUE(parser.is_done());
    return router.handle(parser.get());
  }
};

json body_of(const regait::web::Response& r) { return json::parse(r.body()); }

TEST(Router, TheFuzzersCrashingInputIsAnswered404) {
  // fuzz/router_fuzz.cpp's input (build-fuzz/crashes/router-crash-6e2ee57b…): a PUT whose
  // path has the byte 0xe7.
  const std::string raw =
      "PUT /\xe7" "api/controller HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer fuzz-token-0123456789abcdef\r\n"
      "Transfer-Encoding: chunked\r\n\r\n12\r\n{\"genome\": \"3f1c2a\r\n4\r\n9b\"}\r\n0\r\n\r\n";
  Fixture f;
  const auto r = f.handle(raw);
  EXPECT_EQ(r.result_int(), 404);
  const json b = body_of(r);  // valid JSON, valid UTF-8
  EXPECT_EQ(b["error"], "not_found");
  EXPECT_EQ(b["message"], "no route /\xef\xbf\xbd" "api/controller") << "the byte is sent as U+FFFD";
}

// fuzz/router_fuzz.cpp's second find (build-fuzz/crashes/router-crash-8d49c510…, after
// 2.8 million executions): a JSON body holding a number no double holds made nlohmann
// throw out_of_range 406, not parse_error, and the router answered 500 internal.
TEST(Router, ANumberTooLargeForADoubleIsMalformedJson400) {
  Fixture f;
  for (const std::string& body : {std::string("\n\n26172E8394ebcdef"), std::string(R"({"joint": "knee_l", "kind": "weak", "param": 1e999})")}) {
    const std::string raw = "POST /api/faults HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + std::string(kToken) +
                            "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
                            "\r\n\r\n" + body;
    const auto r = f.handle(raw);
    EXPECT_EQ(r.result_int(), 400) << body;
    const json b = body_of(r);
    EXPECT_EQ(b["error"], "malformed_json") << b.dump();
    EXPECT_NE(b["message"].get<std::string>().find("number overflow"), std::string::npos) << b.dump();
  }
}

TEST(Router, BytesThatAreNotUtf8InDecodedValuesAndFacadeMessagesAreReplaced) {
  Fixture f;
  // a run id: the 400 quotes it
  const auto run = f.handle("GET /api/runs/%ff/stats HTTP/1.1\r\n\r\n");
  EXPECT_EQ(run.result_int(), 400);
  EXPECT_EQ(body_of(run)["message"], "run id must be a positive integer, got '\xef\xbf\xbd'");
  // the facade quotes a genome id in its 404
  const auto genome = f.handle("GET /api/genomes/%c3%28 HTTP/1.1\r\n\r\n");
  EXPECT_EQ(genome.result_int(), 404);
  EXPECT_EQ(body_of(genome)["error"], "not_found");
  // the facade puts the condition into its answer
  const auto genomes = f.handle("GET /api/genomes?faults=knee_l%fe HTTP/1.1\r\n\r\n");
  EXPECT_EQ(genomes.result_int(), 200);
  EXPECT_EQ(body_of(genomes)["faults"], "knee_l\xef\xbf\xbd");
  // a bad limit
  EXPECT_EQ(f.handle("GET /api/runs?limit=%80 HTTP/1.1\r\n\r\n").result_int(), 400);
  // and valid UTF-8 passes unchanged
  const auto accented = f.handle("GET /api/genomes?faults=gen%C3%A9 HTTP/1.1\r\n\r\n");
  EXPECT_EQ(body_of(accented)["faults"], "gen\xc3\xa9");
}

}  // namespace
