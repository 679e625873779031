add_library(plant STATIC plant.c profile.c hydraulics.c gas.c heave.c pq_valve.c)
target_include_directories(plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant PUBLIC accumunits m)
