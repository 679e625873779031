# Fuzz harnesses, one per parser (see fuzz.h). With ACCUM_FUZZ (clang): libFuzzer targets
# fuzz_<name>, run by fuzz/run.sh for a bounded time each. In every build: replay_<name>, the
# same harness over the seed corpus and the kept reproducers, as the ctest test fuzz_<name>.
set(ACCUM_FUZZERS ini param ctlsock can modbus regmap_cfg hmi identify)
foreach(f IN LISTS ACCUM_FUZZERS)
  if(ACCUM_FUZZ)
    add_executable(fuzz_${f} fuzz_${f}.c)
    target_link_options(fuzz_${f} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${f} PRIVATE accumfw)
  endif()
  add_executable(replay_${f} fuzz_${f}.c replay_main.c)
  target_link_libraries(replay_${f} PRIVATE accumfw)
  if(ACCUM_TESTS)
    add_test(NAME fuzz_${f} COMMAND replay_${f} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${f}
                                    ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${f})
  endif()
endforeach()
