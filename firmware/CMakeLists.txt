# The daemon: its core (the loop's runner, the supervisor, the event log), its services (the
# command socket, the HMI, the flight recorder and its clients, the parameters' files), and the
# program (live.c assembles them on the real HAL; main.c is the command line).
# The loop's runner and the supervisor: the control law's caller and its modes, on the HAL.
add_library(accumcore STATIC core/runner.c core/supervisor.c)
target_include_directories(accumcore PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_link_libraries(accumcore PUBLIC control hal accumbase m)
# The event log: faults, mode changes and parameter changes, to a file and the journal.
add_library(accumevents STATIC core/eventlog.c)
target_link_libraries(accumevents PUBLIC accumcore accumcfg accumbase)
# sd_notify (READY, WATCHDOG, STATUS) under systemd, if libsystemd is there.
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
if(SYSTEMD_FOUND)
  target_link_libraries(accumevents PUBLIC PkgConfig::SYSTEMD)
  target_compile_definitions(accumevents PRIVATE ACCUM_HAVE_SYSTEMD=1)
endif()
# The flight recorder on its own: the configuration checks its settings with its own check.
add_library(accumrec STATIC services/recorder.c)
target_include_directories(accumrec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/services)
# Its rows carry the simulated plant's truth beside the measurements when there is one
# (hal_sim.h's struct only).
target_include_directories(accumrec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core ${PROJECT_SOURCE_DIR}/sim)
target_link_libraries(accumrec PUBLIC accumcore control hal plantcheck accumbase m)
# What the two programs' command lines share (cli.h): the common options, the configuration
# built from them, the output paths' checks, stdout checked at exit.
add_library(accumcli STATIC cli.c)
target_include_directories(accumcli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumcli PUBLIC accumcfg accumbase)
add_library(accumsvc STATIC services/ctlsock.c services/hmi.c services/watch.c
            services/paramio.c services/sockclient.c)
target_include_directories(accumsvc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/services)
target_link_libraries(accumsvc PUBLIC accumcli accumrec accumevents accumcore accumcfg accumbase m)
add_library(accumd STATIC live.c)
target_include_directories(accumd PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumd PUBLIC accumsvc accumevents accumcore accumcfg hal accumbase)
if(SYSTEMD_FOUND)
  target_link_libraries(accumd PUBLIC PkgConfig::SYSTEMD)
  target_compile_definitions(accumd PRIVATE ACCUM_HAVE_SYSTEMD=1)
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
add_library(accumversion STATIC ${ACCUM_VERSION_C})
add_dependencies(accumversion accum_version)
target_include_directories(accumversion PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(accumctl main.c)
target_include_directories(accumctl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumctl PRIVATE accumd accumcli accumversion)
include(GNUInstallDirs)
install(TARGETS accumctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The configuration, the systemd unit and the docs: deploy/CMakeLists.txt.
