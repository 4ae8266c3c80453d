#include <cstdlib>

#include "cluster/session.hpp"

namespace regait::cluster {

bool launched_by_mpi() noexcept {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMIX_RANK") || std::getenv("PMI_SIZE");
}

}  // namespace regait::cluster
