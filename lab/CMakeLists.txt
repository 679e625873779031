# The lab: the simulated scenarios (sim, replay), the papers' reproductions (paper), tuning
# (tune) and identification (identify), as a library for the tests and the benchmarks, and the
# accumlab program that accumctl hands these commands to.
add_library(accumlab STATIC sim.c replay.c paper.c paper001.c tune.c identify.c)
target_include_directories(accumlab PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumlab PUBLIC accumsimbind accumsvc accumevents accumcore accumcfg control plant m)
