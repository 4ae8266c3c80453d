#include <cstdlib>

#include "cluster/session.hpp"

namespace regait::cluster {

bool built_with_mpi() noexcept { return false; }


struct Session::Request {};

Session::Session(std::function<bool()> stop) : stop_(std::move(stop)) {
  throw std::runtime_error(
      "this regait was built without MPI: install Open MPI (apt-get install libopenmpi-dev openmpi-bin), "
      "configure and build again (docs/cluster.md)");
}

Session::~Session() = default;
void Session::wait(Request&) {}
std::string Session::ring(const std::string& to_next) { return to_next; }
std::vector<std::string> Session::gather(const std::string& mine) { return {mine}; }
bool Session::any(bool mine) { return mine; }
void Session::send(int, int, const std::string&) {}
std::optional<Message> Session::receive(std::chrono::milliseconds) { return std::nullopt; }
void Session::abort(int status) { std::_Exit(status); }

}  // namespace regait::cluster
