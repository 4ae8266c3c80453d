# `make install` (docs/daemon.md, "Install"): the binary, the systemd unit and its system
# user, the default configuration and API token (never overwritten), the models.
#
#   <prefix>/bin/regait
#   <prefix>/share/regait/{models/elvina.json,gaits/,genomes/}   REGAIT_DATA_DIR, where the
#                                                                installed binary looks
#   <prefix>/share/doc/regait/daemon.md
#   <unit dir>/regait.service       <prefix>/lib/systemd/system for /usr and /usr/local
#                                   (both on systemd's unit path, leaving /etc/systemd/system
#                                   to the administrator's overrides); /etc/systemd/system
#                                   for any other prefix, which systemd would not search
#   <prefix>/lib/sysusers.d/regait.conf    (the same rule, else /etc/sysusers.d)
#   /etc/regait/regait.json         the default configuration, if none is there
#   /etc/regait/api.token           32 random bytes as hex, root:regait 0640, if none is there
#
# The packaged files name /usr/local and /etc/regait; the installed copies name the real
# prefix and REGAIT_CONFIG_DIR.
set(REGAIT_CONFIG_DIR "/etc/regait" CACHE PATH "The installed daemon's configuration and API token")
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr" OR CMAKE_INSTALL_PREFIX STREQUAL "/usr/local")
  set(regait_system_lib "${CMAKE_INSTALL_PREFIX}/lib")
  set(regait_sysusers_dir "${CMAKE_INSTALL_PREFIX}/lib/sysusers.d")
else()
  set(regait_system_lib "/etc")
  set(regait_sysusers_dir "/etc/sysusers.d")
endif()
set(REGAIT_SYSTEMD_UNIT_DIR "${regait_system_lib}/systemd/system" CACHE PATH "Where the systemd unit goes")
set(REGAIT_SYSUSERS_DIR "${regait_sysusers_dir}" CACHE PATH "Where the sysusers.d entry goes")
set(REGAIT_INSTALL_DATA_DIR "${CMAKE_INSTALL_PREFIX}/share/regait")  # = REGAIT_DATA_DIR in cli/

# The installed unit and config: the packaged ones with their paths replaced.
function(regait_install_copy source output)
  file(READ "${CMAKE_CURRENT_SOURCE_DIR}/${source}" text)
  string(REPLACE "/usr/local/bin/regait" "${CMAKE_INSTALL_FULL_BINDIR}/regait" text "${text}")
  string(REPLACE "/usr/local/share/regait" "${REGAIT_INSTALL_DATA_DIR}" text "${text}")
  string(REPLACE "/usr/local/share/doc/regait" "${CMAKE_INSTALL_FULL_DOCDIR}" text "${text}")
  string(REPLACE "/etc/regait" "${REGAIT_CONFIG_DIR}" text "${text}")
  file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/${output}" CONTENT "${text}" @ONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${source}")
endfunction()
regait_install_copy(regait.service regait.service)
regait_install_copy(regait.json regait.json)

install(TARGETS regait RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
install(FILES "${PROJECT_SOURCE_DIR}/models/elvina.json" "${PROJECT_SOURCE_DIR}/models/elvina-real.json" DESTINATION "${CMAKE_INSTALL_DATADIR}/regait/models")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/models/gaits" "${PROJECT_SOURCE_DIR}/models/genomes"
        DESTINATION "${CMAKE_INSTALL_DATADIR}/regait")
install(FILES "${PROJECT_SOURCE_DIR}/docs/daemon.md" DESTINATION "${CMAKE_INSTALL_DOCDIR}")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/regait.service" DESTINATION "${REGAIT_SYSTEMD_UNIT_DIR}")
install(FILES regait.sysusers DESTINATION "${REGAIT_SYSUSERS_DIR}" RENAME regait.conf)

# Configuration and token: kept when present (install_config.cmake), so a reinstall never
# overwrites the operator's settings or changes the token clients use.
install(CODE "
  set(REGAIT_CONFIG_DIR \"${REGAIT_CONFIG_DIR}\")
  set(REGAIT_CONFIG_SOURCE \"${CMAKE_CURRENT_BINARY_DIR}/regait.json\")
  set(REGAIT_SYSUSERS_FILE \"${REGAIT_SYSUSERS_DIR}/regait.conf\")
  include(\"${CMAKE_CURRENT_SOURCE_DIR}/install_config.cmake\")
")
