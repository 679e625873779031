# Command-line tools beside accumctl.
add_executable(bench_sim bench_sim.c)
target_link_libraries(bench_sim PRIVATE accumfw)
add_executable(bench_roll_change bench_roll_change.c)
target_link_libraries(bench_roll_change PRIVATE accumfw)
add_executable(accum_devsim accum_devsim.c)
target_link_libraries(accum_devsim PRIVATE accumfw)
add_executable(bench_modbus bench_modbus.c)
target_link_libraries(bench_modbus PRIVATE accumsimbind)
add_executable(bench_can bench_can.c)
target_link_libraries(bench_can PRIVATE hal)
add_executable(can_valvesim can_valvesim.c)
target_link_libraries(can_valvesim PRIVATE accumsimbind)
add_executable(can_vm_test can_vm_test.c)
target_link_libraries(can_vm_test PRIVATE hal)
# qemu_exit runs as the VM's last step and is linked static; the sanitizers cannot link static,
# and the qemu test runs in the normal build only.
if(NOT ACCUM_SANITIZE AND NOT ACCUM_FUZZ AND NOT ACCUM_TSAN)
  add_executable(qemu_exit qemu_exit.c)
  target_link_options(qemu_exit PRIVATE -static)
endif()
# The simulated soak (issue 7): hours of line operation, figures per period, a verdict.
add_executable(accum_soak accum_soak.c)
target_link_libraries(accum_soak PRIVATE accumfw)
