#include "web/api_config.hpp"

#include <boost/asio/ip/address.hpp>

namespace regait::web {

bool is_ip_address(const std::string& text) {
  boost::system::error_code ec;
  boost::asio::ip::make_address(text, ec);
  return !ec;
}

}  // namespace regait::web
