# The dashboard in a real browser (tests/dashboard/dashboard_test.cpp): the regait binary,
# Debian's chromium (packaging/install-deps.sh), node and the playwright-core the
# dashboard's lock file installs into the build tree (web/CMakeLists.txt). Without the
# bundle (REGAIT_DASHBOARD_BUNDLE=OFF) there is nothing to test.
if(NOT REGAIT_DASHBOARD_BUNDLE)
  return()
endif()
# Each test starts a daemon and a chromium (two daemons for the restart); the slowest,
# the injection, waits for a diagnosis and, with REGAIT_DASHBOARD_SCREENSHOT, a recovery:
# ~25 s alone, ~60 s under load.
regait_add_test(dashboard/dashboard LIBS Boost::headers nlohmann_json::nlohmann_json Threads::Threads TIMEOUT 300)
target_compile_definitions(test_dashboard_dashboard PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>"
                           REGAIT_NODE="${REGAIT_NODE}" REGAIT_NODE_MODULES="${REGAIT_NODE_MODULES}")
add_dependencies(test_dashboard_dashboard regait)
