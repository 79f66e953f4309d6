cmake_minimum_required(VERSION 3.16)
project(pvacc VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(PVACC_EMBREE4 "Build against Embree 4 instead of Embree 3" OFF)
option(PVACC_BUILD_TESTS "Build the C tests (needs cmocka)" ON)
option(PVACC_BUILD_BENCH "Build the benchmark" ON)
option(PVACC_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(PVACC_BUILD_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)

if(PVACC_SANITIZE)
  # any report aborts the test that caused it
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
# Debian 12 ships Embree 3, Debian 13 Embree 4: take what the system has
if(NOT PVACC_EMBREE4)
  find_package(embree 3 QUIET)
  if(NOT embree_FOUND)
    message(STATUS "pvacc: no Embree 3, building against Embree 4")
    set(PVACC_EMBREE4 ON)
  endif()
endif()
if(PVACC_EMBREE4)
  find_package(embree 4 REQUIRED)
endif()
set(PVACC_EMBREE_TARGET embree)

# One concept per file; every .c under csrc/ is part of the library.
file(GLOB PVACC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/csrc/*.c)
add_library(pvacc SHARED ${PVACC_SOURCES})
target_include_directories(pvacc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
target_compile_definitions(pvacc PRIVATE _DEFAULT_SOURCE)
# -fno-math-errno: sqrt inline (nothing reads errno), so that loops such as the
# weather map's rows vectorise
target_compile_options(pvacc PRIVATE -Wall -Wextra -Wshadow -Wno-unused-parameter -fvisibility=hidden -fno-math-errno)
if(PVACC_EMBREE4)
  target_compile_definitions(pvacc PRIVATE PVACC_EMBREE4=1)
endif()
target_link_libraries(pvacc PRIVATE ${PVACC_EMBREE_TARGET} Threads::Threads m)
# $ORIGIN lets the add-on load the library from its own folder.
set_target_properties(pvacc PROPERTIES C_VISIBILITY_PRESET hidden
                      BUILD_RPATH "\$ORIGIN" INSTALL_RPATH "\$ORIGIN")

add_executable(pvacc_demo tools/pvacc_demo.c)
target_compile_definitions(pvacc_demo PRIVATE _DEFAULT_SOURCE)
target_link_libraries(pvacc_demo PRIVATE pvacc m)

if(PVACC_BUILD_TESTS)
  enable_testing()
  find_library(CMOCKA_LIBRARY cmocka REQUIRED)
  file(GLOB PVACC_C_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/c/test_*.c)
  foreach(test_source ${PVACC_C_TESTS})
    get_filename_component(test_name ${test_source} NAME_WE)
    add_executable(${test_name} ${test_source} tests/c/reference.c)
    # csrc: white-box tests of header-only internals (sampling.h)
    target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/c ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
    target_compile_definitions(${test_name} PRIVATE _DEFAULT_SOURCE
                               PVACC_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
    target_compile_options(${test_name} PRIVATE -Wall -Wextra)
    target_link_libraries(${test_name} PRIVATE pvacc ${CMOCKA_LIBRARY} Threads::Threads m)
    add_test(NAME ${test_name} COMMAND ${test_name})
    set_tests_properties(${test_name} PROPERTIES TIMEOUT 600)
  endforeach()
endif()

if(PVACC_BUILD_BENCH)
  # The ray-origin rule is compiled in so the raw side can regenerate the
  # engine's exact rays.
  add_executable(pvacc_bench bench/bench_engine.c csrc/ray_origin.c)
  target_include_directories(pvacc_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
  target_compile_definitions(pvacc_bench PRIVATE _DEFAULT_SOURCE)
  if(PVACC_EMBREE4)
    target_compile_definitions(pvacc_bench PRIVATE PVACC_EMBREE4=1)
  endif()
  target_link_libraries(pvacc_bench PRIVATE pvacc ${PVACC_EMBREE_TARGET} Threads::Threads m)
endif()

if(PVACC_BUILD_FUZZ)
  # The library's sources compiled into each target with coverage
  # instrumentation, so the fuzzer sees inside the library.
  set(PVACC_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -g -O1)
  add_library(pvacc_fuzz_objects OBJECT ${PVACC_SOURCES})
  target_include_directories(pvacc_fuzz_objects PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
  target_compile_definitions(pvacc_fuzz_objects PRIVATE _DEFAULT_SOURCE)
  if(PVACC_EMBREE4)
    target_compile_definitions(pvacc_fuzz_objects PRIVATE PVACC_EMBREE4=1)
  endif()
  target_compile_options(pvacc_fuzz_objects PRIVATE ${PVACC_FUZZ_FLAGS})
  target_link_libraries(pvacc_fuzz_objects PRIVATE ${PVACC_EMBREE_TARGET})
  file(GLOB PVACC_FUZZ_TARGETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/fuzz_*.c)
  foreach(fuzz_source ${PVACC_FUZZ_TARGETS})
    get_filename_component(fuzz_name ${fuzz_source} NAME_WE)
    add_executable(${fuzz_name} ${fuzz_source} $<TARGET_OBJECTS:pvacc_fuzz_objects>)
    target_include_directories(${fuzz_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_compile_options(${fuzz_name} PRIVATE ${PVACC_FUZZ_FLAGS})
    target_link_options(${fuzz_name} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${fuzz_name} PRIVATE ${PVACC_EMBREE_TARGET} Threads::Threads m)
  endforeach()
endif()
