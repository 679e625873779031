# What every part stands on: the units (units.h, header only), the real-time set-up and the
# ordinary threads' start (rt.h: the HAL's I/O threads start through it too), and files written
# whole (fsutil.h).
find_package(Threads REQUIRED)
add_library(accumbase STATIC rt.c fsutil.c)
target_include_directories(accumbase PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumbase PUBLIC Threads::Threads)
# units.h alone, for the control law and the plant model, which link nothing of the rest.
add_library(accumunits INTERFACE)
target_include_directories(accumunits INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
