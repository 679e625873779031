# cmocka unit and closed-loop tests, run by ctest. Each links the shared set-up of simulated runs
# (sim_fixture.h); check.h, header only, has the comparisons and the case filter of their main.
add_library(accum_sim_fixture STATIC sim_fixture.c)
target_link_libraries(accum_sim_fixture PUBLIC accumfw PkgConfig::CMOCKA)
function(accum_test name)
  add_executable(${name} ${name}.c ${ARGN})
  target_link_libraries(${name} PRIVATE accum_sim_fixture accumfw PkgConfig::CMOCKA)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "CMOCKA_MESSAGE_OUTPUT=stdout")
endfunction()

accum_test(test_pid)
accum_test(test_plant)
accum_test(test_ctl)
accum_test(test_hold)
accum_test(test_params)
# The configuration as INI (params --ini, dump) read back bit for bit: every parameter, every
# value kind, every unit; the dump's chunks; accumctl diff's differences.
accum_test(test_params_ini)
accum_test(test_friction)
accum_test(test_spans)
accum_test(test_hydraulics)
accum_test(test_heave)
accum_test(test_paper)
accum_test(test_control_perf)
accum_test(test_closed_loop)
# Halving the plant's substep leaves the roll-change peak within 0.5 lbf on every preset.
accum_test(test_convergence)
accum_test(test_robust)
accum_test(test_pq)
accum_test(test_regmap)
accum_test(test_cia408)
# The CAN bus-load budget against hand-computed worst-case frame lengths.
accum_test(test_can_budget)
accum_test(test_cia404)
accum_test(test_modbus)
target_compile_definitions(test_modbus PRIVATE PYMODBUS_SLAVE="${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_slave.py"
                           MB_HOSTILE="${CMAKE_CURRENT_SOURCE_DIR}/mb_hostile.py")
accum_test(test_tune)
accum_test(test_identify)
set_tests_properties(test_identify PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# identify on its own log with a bad cell or line planted: refused, exit 2, named; nothing written.
add_test(NAME test_identify_csv COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/identify_csv.sh
         $<TARGET_FILE:accumctl>)
set_tests_properties(test_closed_loop PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# The control step and the loop must not allocate: every malloc-family call is counted.
accum_test(test_alloc)

# The loop's overrun policy on an injected clock.
accum_test(test_runner)

# Only the loop is real-time: after rt_setup every other thread, started before or after it, is
# SCHED_OTHER priority 0 off the loop's CPU, read back per thread id.
accum_test(test_rt_threads)

# The supervisor: faults injected on the sim backends, their detection, reactions and log.
accum_test(test_supervisor)

# The event log's lines: fault values in display units, every change's source, the journal's
# fields; the journal itself where there is one (skipped, 77, where there is none).
accum_test(test_eventlog)
add_test(NAME eventlog_journal COMMAND test_eventlog --journal)
set_tests_properties(eventlog_journal PROPERTIES SKIP_RETURN_CODE 77)
# Faults provoked in sim runs: their lines in the event log, values in display units.
add_test(NAME eventlog_faults COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/eventlog_faults.sh
         $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/eventlog_faults)

# Live tuning: bumpless sets during a run, refusals, the command handler.
accum_test(test_live)

# The HMI's map (legends, addresses, the version register) and its command tags, without sockets.
accum_test(test_hmi)
# The flight recorder's ring against a writer thread, its fault files and its record command.
accum_test(test_recorder)
# The flight recorder in the program: a fault's file in a lock-step run; record on a running sim
# (and a fault's file from the recorder's thread); watch under a pseudo-terminal (script); trend
# to a PNG and to the terminal.
foreach(m IN ITEMS fault record watch trend)
  add_test(NAME recorder_${m} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/recorder.sh $<TARGET_FILE:accumctl>
           ${CMAKE_BINARY_DIR}/recorder ${m})
  set_tests_properties(recorder_${m} PROPERTIES TIMEOUT 300)
endforeach()
target_link_options(test_alloc PRIVATE
  -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc -Wl,--wrap=free)

# sim --replay: a recorded roll change replayed gives its tension trace again (within the log's
# resolution), another tuning differs; bad logs refused naming the file, line, column and value.
add_test(NAME sim_replay COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/replay.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/sim_replay)
# The command line: bad parameters exit 2 with a message naming the parameter and the limit.
add_test(NAME cli_errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors.sh $<TARGET_FILE:accumctl>)
# params --ini read back by --config gives the same file; accumctl diff (0 same, 1 different, 2 a
# file refused); accumctl dump of a running sim --socket equals params --ini of its sources.
add_test(NAME params_ini COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/params_ini.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/params_ini)
# Named recipes (recipe.dir) loaded into a running sim over its socket, all or nothing as a reload.
add_test(NAME ctlsock_recipe COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/recipe.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/ctlsock_recipe)
# Every subcommand's --help is its own (the commands read from main.c); --version and -V, the
# revision "unknown" outside a git checkout.
add_test(NAME cli_help COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_help.sh $<TARGET_FILE:accumctl>
         ${PROJECT_SOURCE_DIR}/firmware/main.c ${PROJECT_VERSION} ${PROJECT_SOURCE_DIR}
         ${CMAKE_COMMAND} ${CMAKE_BINARY_DIR}/cli_help)
# The gnuplot scripts beside sim's and paper's plots redraw them when run from /.
add_test(NAME plot_anywhere COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/plot_anywhere.sh
         $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/plot_anywhere)
# Bad inputs (config files, CLI values, output files, logs, socket commands), the table in docs/hardening.md.
add_test(NAME bad_inputs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/bad_inputs)
# Outputs that cannot be written or must not be (a full device, a file-size limit, stdout, two
# options naming one file, an output over its input): the failure named, nothing lost.
add_test(NAME refuse_outputs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/refuse_outputs.sh
         $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/refuse_outputs)
# bench_roll_change: an unknown suite or option exits 2 naming the value and the accepted ones.
add_test(NAME bench_args COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bench_args.sh
         $<TARGET_FILE:bench_roll_change> ${CMAKE_BINARY_DIR}/bench_args)
add_test(NAME ctlsock COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ctlsock.sh $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/ctlsock)
# SIGHUP's reload, all or nothing: live changes that hold only together applied at one tick; a
# change refused whole.
add_test(NAME ctlsock_reload COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ctlsock_reload.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/ctlsock_reload)
# Values refused whole at configuration time (continuation lines, Modbus hosts, numbers,
# choices, booleans), rows of the bad-input table in docs/hardening.md.
add_test(NAME bad_inputs_refuse_config COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/refuse_config.sh
         $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/refuse_config)
# The command socket's path: a file that is not a socket, another controller's socket, a path
# too long for a socket's address are refused and left as they are; --hmi needs --socket.
add_test(NAME refuse_socket COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/refuse_socket.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/refuse_socket)
# Silent clients do not delay an operator's status; the client's timeout against a mute server.
add_test(NAME sock_clients COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sock_clients.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/sock_clients)
# SIGINT, SIGTERM and SIGHUP at any moment of a sim: a consistent end, everything written.
add_test(NAME sim_signals COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sim_signals.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/sim_signals)
# cmake --install --prefix /usr and --prefix /usr/local into a DESTDIR: GNUInstallDirs' layout
# for each, the unit's paths following the prefix given at install time.
foreach(p IN ITEMS usr usr/local)
  string(REPLACE "/" "_" n ${p})
  add_test(NAME install_layout_${n} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_layout.sh
           ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/install_layout_${n} /${p})
endforeach()
# The same in a running controller: every thread of accumctl sim --realtime --rt read back from
# /proc (accumctl run needs CAN: qemu_can checks it there). Skips (77) without SCHED_FIFO.
add_test(NAME rt_threads COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rt_threads.sh $<TARGET_FILE:accumctl>
         ${CMAKE_BINARY_DIR}/rt_threads)
set_tests_properties(rt_threads PROPERTIES SKIP_RETURN_CODE 77)
# The Debian package (cpack -G DEB) installed into an empty root with dpkg --root and purged.
add_test(NAME install_deb_package COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deb_package.sh ${CMAKE_BINARY_DIR}
         ${CMAKE_BINARY_DIR}/deb_package)
set_tests_properties(install_deb_package PROPERTIES SKIP_RETURN_CODE 77)
# The installed accumctl@.service under systemd-analyze: verify clean, security exposure <= 3.0.
# Skips (77) without systemd-analyze.
add_test(NAME unit_hardening COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unit_hardening.sh ${CMAKE_BINARY_DIR}
         ${CMAKE_BINARY_DIR}/unit_hardening)
set_tests_properties(unit_hardening PROPERTIES SKIP_RETURN_CODE 77)
# The command socket as the unit sets it up: RuntimeDirectoryMode=0755, the socket 0660 and
# sock.group's; a member connects, anyone else and the old 0750 directory are refused. Root.
add_test(NAME unit_socket_group COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unit_socket_group.sh
         $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/unit_socket_group)
set_tests_properties(unit_socket_group PROPERTIES SKIP_RETURN_CODE 77)
add_test(NAME hmi COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hmi.sh $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/hmi)
# The HMI's refusals over raw Modbus TCP (Debian's python3, stdlib only): enumeration, boolean
# and numeric tags take only exact values; 8 panels at once, none holding another, at most
# hmi.max_clients, idle ones closed; addresses outside the map answer exception 2.
foreach(c IN ITEMS enum bool number clients idle map)
  add_test(NAME hmi_${c} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/hmi_refuse.py
           $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/hmi_refuse ${c})
endforeach()
# The HMI as a panel builder uses it, through pymodbus's client (a Modbus client the project
# does not otherwise use): the CSV and JSON exports against the text map and the version
# register; the command tags acknowledge a latched fault and ask for STANDBY and RUN, and are
# refused with hmi.write off.
foreach(c IN ITEMS export ack mode off)
  add_test(NAME hmi_panel_${c} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/hmi_panel.py
           $<TARGET_FILE:accumctl> ${CMAKE_BINARY_DIR}/hmi_panel ${c})
endforeach()
# accum_devsim's CAN sensor options: bad uses exit 2 naming the value and the rule.
add_test(NAME devsim_can_args COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/devsim_can_args.sh $<TARGET_FILE:accum_devsim>)
# Replies no device should send (another unit id, protocol id 0x0100, a wrong MBAP length,
# transaction id, function code or byte count, an exception, 3e38 bar), from a hostile server:
# modbus-read shows none of them as a good value and counts each under its own name.
add_test(NAME test_modbus_hostile COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/modbus_hostile.sh
         $<TARGET_FILE:accumctl> ${CMAKE_CURRENT_SOURCE_DIR}/mb_hostile.py)
set_tests_properties(test_modbus_hostile PROPERTIES TIMEOUT 120)
add_test(NAME modbus_devsim COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/modbus_devsim.sh $<TARGET_FILE:accumctl> $<TARGET_FILE:accum_devsim>)

# The closed loop over the real protocol stacks on the host, in lock-step: Modbus TCP on
# loopback and RTU on a pseudo-terminal, CiA 408 over a socketpair; byte-identical runs, within
# 2 % of the in-process run.
add_test(NAME bus_lockstep COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bus_lockstep.sh $<TARGET_FILE:accumctl>
         ${CMAKE_CURRENT_SOURCE_DIR}/bus_lockstep.ini ${CMAKE_BINARY_DIR}/bus_lockstep)
set_tests_properties(bus_lockstep PROPERTIES TIMEOUT 600)
add_test(NAME bus_lockstep_can COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bus_lockstep_can.sh
         $<TARGET_FILE:accumctl> ${CMAKE_CURRENT_SOURCE_DIR}/bus_lockstep_can.ini
         ${CMAKE_BINARY_DIR}/bus_lockstep_can)
set_tests_properties(bus_lockstep_can PROPERTIES TIMEOUT 600)

# The CAN backend on a real kernel CAN stack: Debian's kernel under qemu with vcan (this
# machine's kernel has no CAN). Normal build only: the sanitizer runtimes are not in the VM.
if(NOT ACCUM_SANITIZE AND NOT ACCUM_TSAN)
  add_test(NAME qemu_can COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/qemu_can.sh
           $<TARGET_FILE_DIR:can_vm_test> ${CMAKE_BINARY_DIR}/qemu_can $<TARGET_FILE:accumctl>)
  set_tests_properties(qemu_can PROPERTIES TIMEOUT 1200)
endif()

# Every ./run.sh command but test, in a fresh copy of the tree and from another directory, and
# accumctl's outputs in an empty directory: each makes the folder it writes into. Normal build
# only: the copy builds once more (40 s here), which the sanitizer builds need not
# repeat. About 2 minutes on 2 cores; the timeout leaves room for run.sh's installs.
if(NOT ACCUM_SANITIZE AND NOT ACCUM_TSAN)
  add_test(NAME fresh_clone COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fresh_clone.sh ${PROJECT_SOURCE_DIR}
           ${CMAKE_BINARY_DIR}/fresh_clone $<TARGET_FILE:accumctl>)
  set_tests_properties(fresh_clone PROPERTIES TIMEOUT 1500)
endif()

# What the soak needs and found: a NaN reading no longer poisons a PID; the sim's profile and
# friction changed during a run.
accum_test(test_long_run)

# The simulated soak, shortened: 2 h of roll changes, drift and dropouts, every stability
# criterion checked (accum_soak --check exits 1 naming the criterion that failed). It runs on
# the simulation's clock; its time limit is a cap for a hang: the longest runs measured took
# 15 s (normal build, other work on the machine) and 65 s (ASan, two cores kept busy).
add_test(NAME soak_short COMMAND accum_soak --hours 2 --period-min 30 --dropouts-per-hour 12
         --check)
set_tests_properties(soak_short PROPERTIES TIMEOUT 600)

# A few simulated minutes of the soak under valgrind memcheck: no error, no leak (normal build
# only: the sanitizers' runtime and valgrind do not mix). Without valgrind the test fails. Its
# time limit is a cap for a hang: the longest run measured took 50 s, with two cores kept busy.
if(NOT ACCUM_SANITIZE AND NOT ACCUM_TSAN)
  add_test(NAME soak_valgrind COMMAND sh -c
           "command -v valgrind >/dev/null || { echo 'soak_valgrind: valgrind is not installed (Debian: apt-get install valgrind)' >&2; exit 1; }; exec valgrind --tool=memcheck --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect \"$0\" --hours 0.2 --period-min 6 --rc-every-min 4 --dropouts-per-hour 60"
           $<TARGET_FILE:accum_soak>)
  set_tests_properties(soak_valgrind PROPERTIES TIMEOUT 900)
endif()
# The daemon apart from the lab: accumctl links no symbol of the lab's library, the sim binding
# or the plant's dynamics (nm), no gnuplot caller; the lab's commands still run through it.
add_test(NAME daemon_apart COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/daemon_apart.sh
         $<TARGET_FILE:accumctl> $<TARGET_FILE:accumlablib> $<TARGET_FILE:accumsimbind>
         $<TARGET_FILE:plant>)
# docs/parameters.md is generated from the parameter table (accumctl params --markdown) and
# checked against it here, so that it cannot go stale.
add_test(NAME params_doc COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/params_doc.sh $<TARGET_FILE:accumctl>
         ${PROJECT_SOURCE_DIR}/docs/parameters.md)
