# The lab: the simulated scenarios (sim, replay), the papers' reproductions (paper), tuning
# (tune) and identification (identify), as a library for the tests and the benchmarks, and the
# accumlab program that accumctl hands these commands to.
add_library(accumlablib STATIC plot.c trend.c sim.c replay.c paper.c paper001.c tune.c identify.c)
target_include_directories(accumlablib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumlablib PUBLIC accumcli accumsimbind accumsvc accumevents accumcore accumcfg control plant m)
# The program, beside accumctl in the build tree as it is installed, so that accumctl finds it.
add_executable(accumlab main.c)
target_include_directories(accumlab PRIVATE ${PROJECT_SOURCE_DIR}/firmware)
target_link_libraries(accumlab PRIVATE accumlablib accumversion)
set_target_properties(accumlab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/firmware)
include(GNUInstallDirs)
install(TARGETS accumlab RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Everything, for the tests, the fuzzers and the benchmarks, which drive the same code the
# programs run.
add_library(accumfw INTERFACE)
target_link_libraries(accumfw INTERFACE accumlablib accumd)
