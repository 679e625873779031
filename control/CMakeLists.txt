add_library(control STATIC pid.c ctl.c hold.c)
target_include_directories(control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(control PUBLIC accumunits m)
