find_package(Threads REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
add_library(hal STATIC hal_sim.c rng.c regmap.c modbus_bus.c mb_slave.c hal_modbus.c cia408.c hal_can.c
            can_valve_dev.c hal_clock.c can_budget.c
            cia404.c hal_cansensor.c can_sensor_dev.c)
target_include_directories(hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# accumrt (firmware/rt.c): the I/O threads start as ordinary threads, off the loop's CPU.
target_link_libraries(hal PUBLIC plant m PkgConfig::MODBUS Threads::Threads accumrt)
