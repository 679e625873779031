# The deployment: the example configuration, the templated systemd unit accumctl@.service, the
# service user (sysusers.d), the README and the docs. GNUInstallDirs throughout, applied to the
# prefix the installation has (`cmake --install --prefix P` included): install_deploy.cmake
# finds the directories then, with GNUInstallDirs' rules (the prefix /usr has its sysconfdir
# at /etc, /opt/X at /etc/opt/X), and writes the unit's paths from them.
include(GNUInstallDirs)

# systemd's directory VAR (systemdsystemunitdir, sysusersdir) from its pkg-config file, for the
# prefix /usr: the distribution's own (/lib/systemd/system and /usr/lib/sysusers.d on Debian
# 12). Any other prefix P gets P/lib/systemd/system and P/lib/sysusers.d (what the file says
# for P; systemd looks in /usr/local/lib/... too). Without the file, lib/... under /usr.
function(accum_systemd_dir out var fallback)
  set(dir "")
  if(PKG_CONFIG_EXECUTABLE)
    execute_process(COMMAND ${PKG_CONFIG_EXECUTABLE} --variable=${var} systemd
                    OUTPUT_VARIABLE dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET
                    RESULT_VARIABLE rc)
    if(NOT rc EQUAL 0)
      set(dir "")
    endif()
  endif()
  if(NOT dir)
    set(dir "/usr/${fallback}")
  endif()
  set(${out} "${dir}" PARENT_SCOPE)
endfunction()
accum_systemd_dir(ACCUM_SYSTEMD_USR_UNITDIR systemdsystemunitdir lib/systemd/system)
accum_systemd_dir(ACCUM_SYSTEMD_USR_SYSUSERSDIR sysusersdir lib/sysusers.d)
set(ACCUM_SYSTEMD_UNITDIR "" CACHE PATH
    "systemd's system unit directory (empty: systemd.pc's for the prefix /usr, else PREFIX/lib/systemd/system)")
set(ACCUM_SYSUSERSDIR "" CACHE PATH
    "the sysusers.d directory (empty: systemd.pc's for the prefix /usr, else PREFIX/lib/sysusers.d)")

set(ACCUM_DEPLOY_VARS "
  set(ACCUM_SRC \"${CMAKE_CURRENT_SOURCE_DIR}\")
  set(ACCUM_BIN \"${CMAKE_CURRENT_BINARY_DIR}\")
  set(ACCUM_USR_UNITDIR \"${ACCUM_SYSTEMD_USR_UNITDIR}\")
  set(ACCUM_USR_SYSUSERSDIR \"${ACCUM_SYSTEMD_USR_SYSUSERSDIR}\")
  set(ACCUM_UNITDIR \"${ACCUM_SYSTEMD_UNITDIR}\")
  set(ACCUM_SYSUSERSDIR \"${ACCUM_SYSUSERSDIR}\")
  set(CMAKE_INSTALL_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(CMAKE_INSTALL_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(CMAKE_INSTALL_LIBDIR \"${CMAKE_INSTALL_LIBDIR}\")
  set(CMAKE_INSTALL_DATAROOTDIR \"${CMAKE_INSTALL_DATAROOTDIR}\")
  set(CMAKE_INSTALL_DOCDIR \"${CMAKE_INSTALL_DOCDIR}\")
")
install(CODE "${ACCUM_DEPLOY_VARS}
  include(\"${CMAKE_CURRENT_SOURCE_DIR}/install_deploy.cmake\")")
message(STATUS "accumctl: configuration in ${CMAKE_INSTALL_FULL_SYSCONFDIR}/accumctl, "
               "binary in ${CMAKE_INSTALL_FULL_BINDIR} (for the prefix ${CMAKE_INSTALL_PREFIX})")

install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The pages the README points to, beside it as in the source tree.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs DESTINATION ${CMAKE_INSTALL_DOCDIR})

