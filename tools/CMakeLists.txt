# Command-line tools beside accumctl.
add_executable(bench_sim bench_sim.c)
target_link_libraries(bench_sim PRIVATE accumfw)
add_executable(bench_roll_change bench_roll_change.c)
target_link_libraries(bench_roll_change PRIVATE accumfw)
add_executable(accum_devsim accum_devsim.c)
target_link_libraries(accum_devsim PRIVATE accumfw)
add_executable(bench_modbus bench_modbus.c)
target_link_libraries(bench_modbus PRIVATE hal)
