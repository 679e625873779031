cmake_minimum_required(VERSION 3.25)
project(accumctl VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(ACCUM_WERROR "Treat warnings as errors" OFF)
option(ACCUM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ACCUM_TESTS "Build the cmocka tests" ON)

add_compile_options(-Wall -Wextra -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
# Bit-identical simulation: no contraction of a*b+c into FMA, so the result does not
# depend on which instructions the compiler happens to pick.
add_compile_options(-ffp-contract=off)
add_compile_definitions(_DEFAULT_SOURCE)
if(ACCUM_WERROR)
  add_compile_options(-Werror)
endif()
if(ACCUM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(INIH REQUIRED IMPORTED_TARGET inih)

add_subdirectory(plant_model)
add_subdirectory(control)
add_subdirectory(hal)
add_subdirectory(firmware)
add_subdirectory(tools)

if(ACCUM_TESTS)
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
  enable_testing()
  add_subdirectory(tests)
endif()
