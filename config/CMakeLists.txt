# The configuration: the parameter table, presets, INI files, derivation and checks, and the
# units a person may type (unit_parse.h).
add_library(accumcfg STATIC params.c unit_parse.c)
target_include_directories(accumcfg PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(accumcfg PUBLIC accumrec accumcore control hal plantcheck accumbase PkgConfig::INIH m)
# struct accum_config holds every module's settings, so this sees the headers of the modules it
# configures; it links the supervisor's and the recorder's, whose checks it calls, and none of
# the simulated plant's binding (hal_sim.h's settings struct only).
target_include_directories(accumcfg PUBLIC ${PROJECT_SOURCE_DIR}/sim)
# The table's rows are declared beside the modules they configure (control/params.def,
# hal/can_params.def, ...), and included by their paths from the top.
target_include_directories(accumcfg PRIVATE ${PROJECT_SOURCE_DIR})
