# Processes that work together across machines: MPI, optional (found at the top level).
# Built without it, the same interface says so (cluster::built_with_mpi() is false and a
# Session cannot be made), and everything else builds and runs as before.
if(MPI_CXX_FOUND)
  add_library(regait_cluster session.cpp session_mpi.cpp)
  target_link_libraries(regait_cluster PUBLIC MPI::MPI_CXX)
else()
  add_library(regait_cluster session.cpp session_none.cpp)
endif()
target_include_directories(regait_cluster PUBLIC ${PROJECT_SOURCE_DIR})
