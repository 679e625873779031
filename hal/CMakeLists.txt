add_library(hal STATIC hal_sim.c rng.c)
target_include_directories(hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hal PUBLIC plant m)
