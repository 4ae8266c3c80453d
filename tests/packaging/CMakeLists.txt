# The packaged unit under systemd-analyze, and `cmake --install` into a DESTDIR.
regait_add_test(packaging/unit)
target_compile_definitions(test_packaging_unit PRIVATE
  REGAIT_BINARY="$<TARGET_FILE:regait>"
  REGAIT_PACKAGED_UNIT="${PROJECT_SOURCE_DIR}/packaging/regait.service"
  REGAIT_INSTALLED_UNIT="${PROJECT_BINARY_DIR}/packaging/regait.service"
  REGAIT_INSTALL_BINDIR="${CMAKE_INSTALL_FULL_BINDIR}")
add_dependencies(test_packaging_unit regait)

regait_add_test(packaging/install LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(test_packaging_install PRIVATE
  REGAIT_CMAKE="${CMAKE_COMMAND}"
  REGAIT_BUILD_DIR="${PROJECT_BINARY_DIR}"
  REGAIT_INSTALL_PREFIX="${CMAKE_INSTALL_PREFIX}"
  REGAIT_INSTALL_BINDIR="${CMAKE_INSTALL_FULL_BINDIR}"
  REGAIT_CONFIG_DIR="${REGAIT_CONFIG_DIR}"
  REGAIT_SYSTEMD_UNIT_DIR="${REGAIT_SYSTEMD_UNIT_DIR}"
  REGAIT_SYSUSERS_DIR="${REGAIT_SYSUSERS_DIR}"
  REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_packaging_install regait)
