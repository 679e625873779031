# Run by cmake --install (install(CODE) in deploy/CMakeLists.txt, which sets the configured
# directories first): the example configuration into SYSCONFDIR/accumctl, the sysusers.d entry,
# and accumctl@.service written with this installation's paths and installed. The directories
# are GNUInstallDirs' for CMAKE_INSTALL_PREFIX as it is now, so `--prefix P` moves the unit's
# paths with the files.
include(GNUInstallDirs)
foreach(d BINDIR SYSCONFDIR DOCDIR)
  GNUInstallDirs_get_absolute_install_dir(ACCUM_FULL_${d} CMAKE_INSTALL_${d} ${d})
endforeach()
string(REGEX REPLACE "/+$" "" accum_prefix "${CMAKE_INSTALL_PREFIX}")
foreach(d UNITDIR SYSUSERSDIR)
  if(ACCUM_${d} AND IS_ABSOLUTE "${ACCUM_${d}}")
    set(ACCUM_FULL_${d} "${ACCUM_${d}}")
  elseif(ACCUM_${d})
    set(ACCUM_FULL_${d} "${accum_prefix}/${ACCUM_${d}}")
  elseif(accum_prefix STREQUAL "/usr")
    set(ACCUM_FULL_${d} "${ACCUM_USR_${d}}")
  elseif(d STREQUAL "UNITDIR")
    set(ACCUM_FULL_${d} "${accum_prefix}/lib/systemd/system")
  else()
    set(ACCUM_FULL_${d} "${accum_prefix}/lib/sysusers.d")
  endif()
endforeach()
set(ACCUM_FULL_CONFDIR "${ACCUM_FULL_SYSCONFDIR}/accumctl")
# Written apart for each DESTDIR and prefix: two installations at once do not share the file.
string(MD5 accum_key "$ENV{DESTDIR}|${accum_prefix}")
set(accum_unit "${ACCUM_BIN}/installed/${accum_key}/accumctl@.service")
configure_file("${ACCUM_SRC}/accumctl@.service.in" "${accum_unit}" @ONLY)
# file(INSTALL) puts DESTDIR in front, and lists each file in the install manifest.
file(INSTALL DESTINATION "${ACCUM_FULL_CONFDIR}" TYPE FILE FILES "${ACCUM_SRC}/accumctl.ini")
file(INSTALL DESTINATION "${ACCUM_FULL_SYSUSERSDIR}" TYPE FILE RENAME accumctl.conf
     FILES "${ACCUM_SRC}/accumctl.sysusers")
file(INSTALL DESTINATION "${ACCUM_FULL_UNITDIR}" TYPE FILE FILES "${accum_unit}")
