# The real-time set-up and the ordinary threads' start (rt.h), apart: the HAL's I/O threads
# start through it too.
find_package(Threads REQUIRED)
add_library(accumrt STATIC rt.c)
target_include_directories(accumrt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumrt PUBLIC Threads::Threads)
# Everything but main() is a library, so the tests drive the same code the program runs.
add_library(accumfw STATIC fsutil.c units.c params.c runner.c supervisor.c inject.c eventlog.c ctlsock.c recorder.c watch.c hmi.c sim.c busrig.c live.c paper.c paper001.c identify.c tune.c)
target_include_directories(accumfw PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumfw PUBLIC control hal accumrt plant PkgConfig::INIH m)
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
# The configuration, the systemd unit and the docs: deploy/CMakeLists.txt.
