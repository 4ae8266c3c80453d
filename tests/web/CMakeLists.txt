# The REST API through the real binary on loopback (tests/web/api_test_util.hpp).
# each Api test starts its own daemon (and evolve run); the recovery test waits for an evolution
regait_add_test(web/api LIBS Boost::headers nlohmann_json::nlohmann_json Threads::Threads TIMEOUT 150)
regait_add_test(web/api_recovery LIBS Boost::headers nlohmann_json::nlohmann_json Threads::Threads TIMEOUT 240)
foreach(name api api_recovery)
  target_compile_definitions(test_web_${name} PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
  add_dependencies(test_web_${name} regait)
endforeach()
regait_add_test(web/metrics LIBS regait_web)
regait_add_test(web/api_server LIBS regait_daemon)
target_compile_definitions(test_web_api_server PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
