# The simulated plant bound to the HAL (hal_sim), its faults (inject), and the device simulators
# that stand in for the valve amplifier and the sensors on a real bus (CANopen devices, a Modbus
# slave, and busrig, which wires them to the real backends). The lab links this; the daemon
# does not.
add_library(accumsimbind STATIC hal_sim.c rng.c inject.c can_dev_io.c can_valve_dev.c can_sensor_dev.c
            mb_slave.c busrig.c)
target_include_directories(accumsimbind PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumsimbind PUBLIC hal plant accumcfg accumbase)
