# The REST/JSON API, the push channel, /metrics and the dashboard (docs/api.md): Boost.Beast
# on an Asio io_context of the server's own. Depends on the daemon only through
# web/daemon_facade.hpp.
#
# The dashboard (web/dashboard/) is compiled in: its JavaScript dependencies come from the
# npm registry as web/package-lock.json pins them (three, uplot, esbuild; playwright-core
# for the Dashboard tests), installed by `npm ci` into the build tree only when
# package.json or the lock file changes; esbuild bundles the page's modules whenever one
# changes; embed_assets.cmake turns page, bundle and style sheet into dashboard_assets.cpp.
# REGAIT_DASHBOARD_BUNDLE=OFF (the default outside the main project, e.g. fuzz/) embeds a
# page that says it was built without it, and needs no node.
set(REGAIT_DASHBOARD_SOURCES
  dashboard/main.js
  dashboard/api.js
  dashboard/stream.js
  dashboard/robot_view.js
  dashboard/plots.js
  dashboard/timeline.js
  dashboard/controls.js
  dashboard/style.css
)
if(PROJECT_NAME STREQUAL "regait")
  set(bundle_default ON)
else()
  set(bundle_default OFF)
endif()
option(REGAIT_DASHBOARD_BUNDLE "bundle the dashboard's JavaScript with npm and esbuild" ${bundle_default})

set(generated ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(bundle_dir ${CMAKE_CURRENT_BINARY_DIR}/bundle)
if(REGAIT_DASHBOARD_BUNDLE)
  find_program(REGAIT_NODE node)
  find_program(REGAIT_NPM npm)
  if(NOT REGAIT_NODE OR NOT REGAIT_NPM)
    message(FATAL_ERROR "web/: the dashboard is bundled with node and npm, not found: run packaging/install-deps.sh "
                        "(Debian's nodejs and npm), or configure with -DREGAIT_DASHBOARD_BUNDLE=OFF")
  endif()
  set(REGAIT_NODE_MODULES ${CMAKE_CURRENT_BINARY_DIR}/npm/node_modules CACHE INTERNAL
      "the dashboard's npm packages (tests/dashboard runs playwright-core from here)")
  set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
  file(MAKE_DIRECTORY ${npm_dir} ${bundle_dir})
  add_custom_command(
    OUTPUT ${npm_dir}/installed.stamp
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json ${npm_dir}
    COMMAND ${REGAIT_NPM} ci --no-audit --no-fund --loglevel=error
    COMMAND ${CMAKE_COMMAND} -E touch ${npm_dir}/installed.stamp
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
    WORKING_DIRECTORY ${npm_dir}
    COMMENT "npm ci: the dashboard's JavaScript packages (web/package-lock.json)"
    VERBATIM)
  list(TRANSFORM REGAIT_DASHBOARD_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/ OUTPUT_VARIABLE dashboard_sources)
  add_custom_command(
    OUTPUT ${bundle_dir}/dashboard.js ${bundle_dir}/dashboard.css
    COMMAND ${CMAKE_COMMAND} -E env NODE_PATH=${npm_dir}/node_modules
            ${npm_dir}/node_modules/.bin/esbuild ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/main.js
            --bundle --minify --format=iife --target=es2020 --charset=ascii --legal-comments=none
            --outfile=${bundle_dir}/dashboard.js --log-level=warning
    DEPENDS ${npm_dir}/installed.stamp ${dashboard_sources}
    COMMENT "esbuild: the dashboard's bundle (web/dashboard/)"
    VERBATIM)
  set(dashboard_js ${bundle_dir}/dashboard.js)
  set(dashboard_css ${bundle_dir}/dashboard.css)
else()
  set(dashboard_js ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/unbundled.js)
  set(dashboard_css ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/style.css)
endif()
add_custom_command(
  OUTPUT ${generated}/web/dashboard_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DHTML=${CMAKE_CURRENT_SOURCE_DIR}/dashboard.html -DJS=${dashboard_js} -DCSS=${dashboard_css}
          -DOUT=${generated}/web/dashboard_assets.cpp -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.html ${dashboard_js} ${dashboard_css}
  COMMENT "the dashboard, compiled in (web/embed_assets.cmake)"
  VERBATIM)

add_library(regait_web
  api_config.cpp
  api_token.cpp
  metrics.cpp
  router.cpp
  connections.cpp
  http_session.cpp
  listener.cpp
  stream_session.cpp
  stream_hub.cpp
  api_server.cpp
  ${generated}/web/dashboard_assets.cpp
)
target_include_directories(regait_web PUBLIC ${PROJECT_SOURCE_DIR})
# base for logging; nothing else of ours (the daemon is reached through daemon_facade.hpp).
target_link_libraries(regait_web PUBLIC Boost::headers nlohmann_json::nlohmann_json Threads::Threads PRIVATE regait_base)
