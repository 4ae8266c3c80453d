# The REST API through the real binary on loopback (tests/web/api_test_util.hpp).
foreach(name api api_recovery)
  regait_add_test(web/${name} LIBS Boost::headers nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_definitions(test_web_${name} PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
  add_dependencies(test_web_${name} regait)
endforeach()
regait_add_test(web/metrics LIBS regait_web)
