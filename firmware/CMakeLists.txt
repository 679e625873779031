# The real-time set-up and the ordinary threads' start (rt.h), apart: the HAL's I/O threads
# start through it too.
find_package(Threads REQUIRED)
add_library(accumrt STATIC rt.c)
target_include_directories(accumrt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumrt PUBLIC Threads::Threads)
# Everything but main() is a library, so the tests drive the same code the program runs.
add_library(accumfw STATIC fsutil.c units.c params.c paramio.c runner.c supervisor.c inject.c eventlog.c ctlsock.c recorder.c watch.c hmi.c sim.c busrig.c live.c paper.c paper001.c identify.c tune.c replay.c)
target_include_directories(accumfw PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumfw PUBLIC control hal accumrt plant PkgConfig::INIH m)
# sd_notify (READY, WATCHDOG, STATUS) under systemd, if libsystemd is there.
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
if(SYSTEMD_FOUND)
  target_link_libraries(accumfw PUBLIC PkgConfig::SYSTEMD)
  target_compile_definitions(accumfw PRIVATE ACCUM_HAVE_SYSTEMD=1)
endif()

# accumctl --version: the project's version and the git revision of the source, found at each
# build (version.cmake), not only when cmake last ran.
find_package(Git QUIET)
set(ACCUM_VERSION_C ${CMAKE_CURRENT_BINARY_DIR}/accum_version.c)
add_custom_target(accum_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${ACCUM_VERSION_C}
          -DVERSION=${PROJECT_VERSION} -DGIT=${GIT_EXECUTABLE}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake
  BYPRODUCTS ${ACCUM_VERSION_C}
  COMMENT "accumctl version and git revision"
  VERBATIM)
add_executable(accumctl main.c ${ACCUM_VERSION_C})
add_dependencies(accumctl accum_version)
target_link_libraries(accumctl PRIVATE accumfw)
include(GNUInstallDirs)
install(TARGETS accumctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The configuration, the systemd unit and the docs: deploy/CMakeLists.txt.
