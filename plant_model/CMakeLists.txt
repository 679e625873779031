# The plant's and the heave rig's parameter checks, and the formulas the configuration derives
# plant coefficients with (the pipe's, the gas's), on their own: the configuration links these,
# not the dynamics.
add_library(plantcheck STATIC params_check.c hydraulics.c gas.c)
target_include_directories(plantcheck PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plantcheck PUBLIC accumunits m)
# The nonlinear plant of the papers: carriage, spans, valve, cylinders, friction, the gas spring,
# the heave rig, the p/Q valve, the line's speed profile.
add_library(plant STATIC plant.c profile.c heave.c pq_valve.c)
target_include_directories(plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant PUBLIC plantcheck accumunits m)
