# The REST/JSON API, /metrics and the dashboard (docs/api.md): Boost.Beast on an Asio
# io_context of the server's own. Depends on the daemon only through web/daemon_facade.hpp.
# The dashboard page, compiled in (re-generated when dashboard.html changes).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.html DASHBOARD_HTML)
configure_file(dashboard_html.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/web/dashboard_html.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS dashboard.html)

add_library(regait_web
  api_config.cpp
  api_token.cpp
  metrics.cpp
  router.cpp
  connections.cpp
  http_session.cpp
  listener.cpp
  api_server.cpp
)
target_include_directories(regait_web PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
# base for logging; nothing else of ours (the daemon is reached through daemon_facade.hpp).
target_link_libraries(regait_web PUBLIC Boost::headers nlohmann_json::nlohmann_json Threads::Threads PRIVATE regait_base)
