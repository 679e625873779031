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

# A Debian package: `cpack -G DEB` in the build directory (accumctl_VERSION_ARCH.deb), the
# prefix /usr, the files where `cmake --install --prefix /usr` puts them (DESTDIR, so the unit's
# paths are /usr's), the libraries' packages from dpkg-shlibdeps (dpkg-dev; else a fixed list), the maintainer scripts in
# debian/ (the user from sysusers.d; the example configuration a conffile).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME accumctl)
set(CPACK_PACKAGE_VENDOR "accumctl")
set(CPACK_PACKAGE_CONTACT "accumctl maintainers <maintainers@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "tension and pressure controller for a hydraulic strip accumulator")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_SET_DESTDIR ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
find_program(ACCUM_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(ACCUM_DPKG_SHLIBDEPS)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
else()
  # Without dpkg-dev: Debian 12's packages of the libraries accumctl links.
  set(CPACK_DEBIAN_PACKAGE_DEPENDS "libc6 (>= 2.34), libinih1, libmodbus5 (>= 3.1.6), libsystemd0")
endif()
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS systemd)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm ${CMAKE_CURRENT_SOURCE_DIR}/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
