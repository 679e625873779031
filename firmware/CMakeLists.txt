# Everything but main() is a library, so the tests drive the same code the program runs.
add_library(accumfw STATIC units.c params.c runner.c supervisor.c inject.c eventlog.c ctlsock.c rt.c sim.c live.c paper.c paper001.c identify.c tune.c)
target_include_directories(accumfw PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumfw PUBLIC control hal plant PkgConfig::INIH m)

add_executable(accumctl main.c)
target_link_libraries(accumctl PRIVATE accumfw)
install(TARGETS accumctl RUNTIME DESTINATION bin)
