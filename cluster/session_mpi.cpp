#include <mpi.h>
#include <time.h>

#include <climits>
#include <cstdlib>
#include <memory>

#include "cluster/session.hpp"

namespace regait::cluster {

namespace {

// Collectives run on a duplicate of MPI_COMM_WORLD, so that no point-to-point message
// of send()/receive() can ever match one of theirs.
MPI_Comm g_collective = MPI_COMM_NULL;

constexpr int kRingSizeTag = 1;
constexpr int kRingBytesTag = 2;

void check(int code, const char* what) {
  if (code == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(code, text, &length);
  throw std::runtime_error(std::string(what) + ": " + std::string(text, static_cast<std::size_t>(length)));
}

int checked_size(const std::string& bytes) {
  if (bytes.size() > static_cast<std::size_t>(INT_MAX)) throw std::length_error("MPI message over 2 GiB");
  return static_cast<int>(bytes.size());
}

void nap() {
  const timespec pause{0, 200'000};  // 0.2 ms: a wait costs no core
  ::nanosleep(&pause, nullptr);
}

}  // namespace

bool built_with_mpi() noexcept { return true; }


struct Session::Request {
  std::vector<MPI_Request> pending;
};

Session::Session(std::function<bool()> stop) : stop_(std::move(stop)) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized) throw std::logic_error("cluster::Session: MPI is already initialised in this process");
  int provided = 0;
  check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  // errors come back as codes (and exceptions here), not as the default abort
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  check(MPI_Comm_dup(MPI_COMM_WORLD, &g_collective), "MPI_Comm_dup");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  MPI_Comm local = MPI_COMM_NULL;
  check(MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &local),
        "MPI_Comm_split_type");
  MPI_Comm_size(local, &local_size_);
  MPI_Comm_free(&local);
  char name[MPI_MAX_PROCESSOR_NAME];
  int length = 0;
  MPI_Get_processor_name(name, &length);
  host_.assign(name, static_cast<std::size_t>(length));
}

Session::~Session() {
  MPI_Comm_free(&g_collective);
  MPI_Finalize();
}

void Session::wait(Request& request) {
  while (true) {
    int done = 0;
    check(MPI_Testall(static_cast<int>(request.pending.size()), request.pending.data(), &done, MPI_STATUSES_IGNORE),
          "MPI_Testall");
    if (done) return;
    if (stop_ && stop_()) {
      // the requests stay pending: the job is ending, and MPI_Finalize or the launcher
      // takes them down with it
      throw Interrupted("stopped while waiting for another rank");
    }
    nap();
  }
}

std::string Session::ring(const std::string& to_next) {
  if (size_ == 1) return to_next;
  const int next = (rank_ + 1) % size_;
  const int previous = (rank_ + size_ - 1) % size_;
  int outgoing = checked_size(to_next);
  int incoming = 0;
  Request sizes{std::vector<MPI_Request>(2)};
  check(MPI_Irecv(&incoming, 1, MPI_INT, previous, kRingSizeTag, g_collective, &sizes.pending[0]), "MPI_Irecv");
  check(MPI_Isend(&outgoing, 1, MPI_INT, next, kRingSizeTag, g_collective, &sizes.pending[1]), "MPI_Isend");
  wait(sizes);
  std::string received(static_cast<std::size_t>(incoming), '\0');
  Request bytes{std::vector<MPI_Request>(2)};
  check(MPI_Irecv(received.data(), incoming, MPI_CHAR, previous, kRingBytesTag, g_collective, &bytes.pending[0]),
        "MPI_Irecv");
  check(MPI_Isend(to_next.data(), outgoing, MPI_CHAR, next, kRingBytesTag, g_collective, &bytes.pending[1]),
        "MPI_Isend");
  wait(bytes);
  return received;
}

std::vector<std::string> Session::gather(const std::string& mine) {
  if (size_ == 1) return {mine};
  int length = checked_size(mine);
  std::vector<int> lengths(rank_ == 0 ? static_cast<std::size_t>(size_) : 0);
  Request sizes{std::vector<MPI_Request>(1)};
  check(MPI_Igather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, g_collective, &sizes.pending[0]),
        "MPI_Igather");
  wait(sizes);
  std::vector<int> offsets(lengths.size());
  std::string all;
  if (rank_ == 0) {
    long long total = 0;
    for (std::size_t r = 0; r < lengths.size(); ++r) {
      offsets[r] = static_cast<int>(total);
      total += lengths[r];
    }
    if (total > INT_MAX) throw std::length_error("MPI gather over 2 GiB");
    all.resize(static_cast<std::size_t>(total));
  }
  Request bytes{std::vector<MPI_Request>(1)};
  check(MPI_Igatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR, 0,
                     g_collective, &bytes.pending[0]),
        "MPI_Igatherv");
  wait(bytes);
  std::vector<std::string> result;
  for (std::size_t r = 0; r < lengths.size(); ++r)
    result.push_back(all.substr(static_cast<std::size_t>(offsets[r]), static_cast<std::size_t>(lengths[r])));
  return result;
}

bool Session::any(bool mine) {
  if (size_ == 1) return mine;
  int local = mine ? 1 : 0;
  int global = 0;
  Request request{std::vector<MPI_Request>(1)};
  check(MPI_Iallreduce(&local, &global, 1, MPI_INT, MPI_MAX, g_collective, &request.pending[0]), "MPI_Iallreduce");
  wait(request);
  return global != 0;
}

void Session::send(int to, int tag, const std::string& bytes) {
  Request request{std::vector<MPI_Request>(1)};
  check(MPI_Isend(bytes.data(), checked_size(bytes), MPI_CHAR, to, tag, MPI_COMM_WORLD, &request.pending[0]),
        "MPI_Isend");
  wait(request);
}

std::optional<Message> Session::receive(std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (true) {
    int arrived = 0;
    MPI_Status status;
    check(MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &arrived, &status), "MPI_Iprobe");
    if (arrived) {
      int count = 0;
      MPI_Get_count(&status, MPI_CHAR, &count);
      Message message{status.MPI_SOURCE, status.MPI_TAG, std::string(static_cast<std::size_t>(count), '\0')};
      check(MPI_Recv(message.bytes.data(), count, MPI_CHAR, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD,
                     MPI_STATUS_IGNORE),
            "MPI_Recv");
      return message;
    }
    if (std::chrono::steady_clock::now() >= end) return std::nullopt;
    if (stop_ && stop_()) throw Interrupted("stopped while waiting for a message");
    nap();
  }
}

void Session::abort(int status) {
  MPI_Abort(MPI_COMM_WORLD, status);
  std::_Exit(status);
}

}  // namespace regait::cluster
