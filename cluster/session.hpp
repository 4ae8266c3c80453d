// cluster::Session: this process as one rank of an MPI job (mpirun, srun), and the few
// exchanges regait's distributed work needs. Nothing here knows about evolution.
//
//   cluster::Session session([] { return stop_signal() != 0; });
//   session.rank(), session.size()
//   std::string from_previous = session.ring(to_next);     // every rank, collective
//   std::vector<std::string> all = session.gather(mine);   // every rank; all at rank 0
//   bool stop = session.any(mine);                         // every rank: logical or
//   session.send(to, tag, bytes); session.receive(timeout) // point to point (work queues)
//
// Every wait polls the request and the `stop` predicate (about every 0.2 ms): when
// `stop` turns true while a rank waits for another, the call throws Interrupted instead
// of blocking. That is how a rank ends cleanly when mpirun turns Ctrl-C into SIGTERM
// (and SIGKILLs its ranks about 2 s later) or when another rank has died.
//
// All calls from the thread that made the Session (MPI_THREAD_FUNNELED). Built without
// MPI (built_with_mpi() false), the constructor throws std::runtime_error saying so.
#pragma once

#include <chrono>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace regait::cluster {

// Whether this build has MPI (CMake found Open MPI or another MPI).
bool built_with_mpi() noexcept;

// Whether an MPI launcher started this process (its environment names a rank: Open MPI's
// OMPI_COMM_WORLD_SIZE, PMIx's PMIX_RANK, Slurm's PMI_SIZE).
bool launched_by_mpi() noexcept;
// The job's number of ranks as the launcher's environment gives it (OMPI_COMM_WORLD_SIZE,
// PMI_SIZE), before MPI is initialised; 1 when not launched by MPI or not said.
int launched_ranks() noexcept;

// A wait ended by the stop predicate.
class Interrupted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Message {
  int from = 0;
  int tag = 0;
  std::string bytes;
};

class Session {
 public:
  // MPI_Init (once per process). `stop` is polled during every wait.
  explicit Session(std::function<bool()> stop);
  // MPI_Finalize, unless abort() ran.
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  int rank() const noexcept { return rank_; }
  int size() const noexcept { return size_; }
  // Ranks of this job on this machine (for a default thread count per rank).
  int local_size() const noexcept { return local_size_; }
  const std::string& host() const noexcept { return host_; }

  // Collective: sends `to_next` to rank + 1 (mod size) and returns what rank - 1 sent.
  std::string ring(const std::string& to_next);
  // Collective: at rank 0 every rank's `mine`, by rank; elsewhere empty.
  std::vector<std::string> gather(const std::string& mine);
  // Collective: true on every rank if `mine` is true on any.
  bool any(bool mine);

  // Point to point: returns once `bytes` are sent (tag >= 0).
  void send(int to, int tag, const std::string& bytes);
  // The next message from any rank, or nothing after `timeout` (0: just a look).
  std::optional<Message> receive(std::chrono::milliseconds timeout);

  // Ends the whole job (MPI_Abort) with `status`: for an error on one rank that the
  // others, waiting in a collective, would never learn of.
  [[noreturn]] void abort(int status);

 private:
  struct Request;
  void wait(Request& request);

  std::function<bool()> stop_;
  int rank_ = 0;
  int size_ = 1;
  int local_size_ = 1;
  std::string host_;
};

}  // namespace regait::cluster
