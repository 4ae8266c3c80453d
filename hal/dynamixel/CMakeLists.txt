# The Dynamixel Protocol 2.0 packet codec alone (the fuzz target builds it too), and
# the backend and the bus emulator over it.
add_library(regait_dxl_protocol protocol.cpp)
target_include_directories(regait_dxl_protocol PUBLIC ${PROJECT_SOURCE_DIR})

add_library(regait_dynamixel
  emulator.cpp
  serial_port.cpp
  dynamixel_hal.cpp
)
target_link_libraries(regait_dynamixel PUBLIC regait_dxl_protocol regait_hal regait_base Threads::Threads)
