# The production HAL: the real backends (Modbus RTU/TCP, CANopen CiA 408 valve and CiA 404
# sensors over SocketCAN), the loop's clock and the CAN bus budget. The simulated plant's
# binding and the device simulators are sim/, which this does not link.
find_package(Threads REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
add_library(hal STATIC hal.c regmap.c modbus_bus.c hal_modbus.c cia408.c hal_can.c hal_clock.c
            can_budget.c cia404.c hal_cansensor.c)
target_include_directories(hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hal PUBLIC accumbase m PkgConfig::MODBUS Threads::Threads)
