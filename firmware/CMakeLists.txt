# Everything but main() is a library, so the tests drive the same code the program runs.
add_library(accumfw STATIC fsutil.c units.c params.c paramio.c runner.c supervisor.c inject.c eventlog.c ctlsock.c rt.c hmi.c sim.c busrig.c live.c paper.c paper001.c identify.c tune.c)
target_include_directories(accumfw PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumfw PUBLIC control hal plant PkgConfig::INIH m)
# sd_notify (READY, WATCHDOG, STATUS) under systemd, if libsystemd is there.
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
if(SYSTEMD_FOUND)
  target_link_libraries(accumfw PUBLIC PkgConfig::SYSTEMD)
  target_compile_definitions(accumfw PRIVATE ACCUM_HAVE_SYSTEMD=1)
endif()

add_executable(accumctl main.c)
target_link_libraries(accumctl PRIVATE accumfw)
include(GNUInstallDirs)
install(TARGETS accumctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The example configuration and the systemd unit (deploy/).
install(FILES ${PROJECT_SOURCE_DIR}/deploy/accumctl.ini
        DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/accumctl)
configure_file(${PROJECT_SOURCE_DIR}/deploy/accumctl.service
               ${CMAKE_CURRENT_BINARY_DIR}/accumctl.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/accumctl.service DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The pages the README points to, beside it as in the source tree.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs DESTINATION ${CMAKE_INSTALL_DOCDIR})
