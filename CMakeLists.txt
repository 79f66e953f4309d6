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

find_package(Threads REQUIRED)
if(PVACC_EMBREE4)
  find_package(embree 4 REQUIRED)
  set(PVACC_EMBREE_TARGET embree)
else()
  find_package(embree 3 REQUIRED)
  set(PVACC_EMBREE_TARGET embree)
endif()

# One concept per file; every .c under csrc/ is part of the library.
file(GLOB PVACC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/csrc/*.c)
add_library(pvacc SHARED ${PVACC_SOURCES})
target_include_directories(pvacc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
target_compile_definitions(pvacc PRIVATE _DEFAULT_SOURCE)
target_compile_options(pvacc PRIVATE -Wall -Wextra -Wshadow -Wno-unused-parameter -fvisibility=hidden)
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
    target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/c)
    target_compile_definitions(${test_name} PRIVATE _DEFAULT_SOURCE)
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
  target_link_libraries(pvacc_bench PRIVATE pvacc ${PVACC_EMBREE_TARGET} Threads::Threads m)
endif()
