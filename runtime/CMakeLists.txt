# impact runtime: header-only C++17 reader of safe-velocity tables and the online
# material estimator. Consumers: find_package(impact) then link impact::table.
cmake_minimum_required(VERSION 3.16)
project(impact_runtime VERSION 0.1.0 LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(IMPACT_TOP_LEVEL ON)
else()
  set(IMPACT_TOP_LEVEL OFF)
endif()
option(IMPACT_BUILD_TESTS "Build the runtime tests" ${IMPACT_TOP_LEVEL})
option(IMPACT_BUILD_EXAMPLES "Build the example control loop" ${IMPACT_TOP_LEVEL})
option(IMPACT_BUILD_BENCH "Build the lookup benchmark" ${IMPACT_TOP_LEVEL})

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

add_library(impact_table INTERFACE)
add_library(impact::table ALIAS impact_table)
set_target_properties(impact_table PROPERTIES EXPORT_NAME table)
target_include_directories(impact_table INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(impact_table INTERFACE cxx_std_17)
# Lookups must round like the Python reader (no fused multiply-add contraction): the headers turn
# contraction off for their own code (include/impact/detail/fp_contract.hpp), so no compile flag is
# forced on consumers.

install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS impact_table EXPORT impactTargets)
install(EXPORT impactTargets NAMESPACE impact:: FILE impactTargets.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/impact)
configure_package_config_file(cmake/impactConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/impactConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/impact)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/impactConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/impactConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/impactConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/impact)
# pkg-config (header-only, so arch-independent: share/pkgconfig): Cflags is the include folder only.
configure_file(cmake/impact.pc.in ${CMAKE_CURRENT_BINARY_DIR}/impact.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/impact.pc DESTINATION ${CMAKE_INSTALL_DATADIR}/pkgconfig)
# ROS 2 workspaces (colcon) find the package by its package.xml; install it as ament expects.
install(FILES package.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/impact_runtime)

set(IMPACT_WARNINGS $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra -Wpedantic -Wconversion -Wshadow>)

if(IMPACT_BUILD_EXAMPLES)
  # The approach controller on a stand-in robot (no libfranka; run by ctest).
  add_executable(panda_loop examples/panda_loop.cpp)
  target_link_libraries(panda_loop PRIVATE impact::table)
  target_compile_options(panda_loop PRIVATE ${IMPACT_WARNINGS})
  # The same controller in franka::Robot::control, only where libfranka's CMake package is found.
  find_package(Franka QUIET)
  if(Franka_FOUND)
    add_executable(franka_loop examples/franka_loop.cpp)
    target_link_libraries(franka_loop PRIVATE impact::table Franka::Franka)
    target_compile_options(franka_loop PRIVATE ${IMPACT_WARNINGS})
    message(STATUS "impact examples: libfranka ${Franka_VERSION} found, building franka_loop")
  else()
    message(STATUS "impact examples: libfranka not found (find_package(Franka)), franka_loop is not built")
  endif()
endif()

if(IMPACT_BUILD_BENCH)
  add_executable(table_bench bench/table_bench.cpp)
  target_link_libraries(table_bench PRIVATE impact::table)
  target_compile_options(table_bench PRIVATE ${IMPACT_WARNINGS})
endif()

if(IMPACT_BUILD_TESTS)
  enable_testing()
  # Test vectors are written by the Python side (runtime/tests/write_vectors.py) into this folder;
  # scripts/test_cpp.sh does it before running ctest.
  set(IMPACT_TEST_VECTORS "${CMAKE_CURRENT_BINARY_DIR}/vectors" CACHE PATH "Folder of the Python-written test vectors")
  find_package(GTest QUIET)
  foreach(name test_table test_rls test_table_robustness test_safe_speed test_built_for)
    add_executable(${name} tests/${name}.cpp)
    target_link_libraries(${name} PRIVATE impact::table)
    target_compile_options(${name} PRIVATE ${IMPACT_WARNINGS})
    target_compile_definitions(${name} PRIVATE IMPACT_TEST_VECTORS_DEFAULT="${IMPACT_TEST_VECTORS}")
    if(GTest_FOUND)
      target_link_libraries(${name} PRIVATE GTest::gtest)
    else()
      target_compile_definitions(${name} PRIVATE IMPACT_MINI_TEST)
    endif()
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES ENVIRONMENT "IMPACT_TEST_VECTORS=${IMPACT_TEST_VECTORS}")
  endforeach()
  # The vector test again, built the way a consumer with an FMA CPU builds by default (GCC contracts
  # a * b + c into one FMA unless told not to): the headers must keep the answers bit for bit anyway.
  include(CheckCXXSourceRuns)
  set(CMAKE_REQUIRED_FLAGS "-mfma -O2")
  check_cxx_source_runs("#include <cmath>\nint main(){volatile double a=1.5,b=2.0,c=0.25; return std::fma(a,b,c)==3.25?0:1;}"
                        IMPACT_HOST_RUNS_FMA)
  unset(CMAKE_REQUIRED_FLAGS)
  if(IMPACT_HOST_RUNS_FMA AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    add_executable(test_table_fma tests/test_table.cpp)
    target_link_libraries(test_table_fma PRIVATE impact::table)
    target_compile_options(test_table_fma PRIVATE -mfma -O2 $<$<CXX_COMPILER_ID:GNU>:-ffp-contract=fast>)
    target_compile_definitions(test_table_fma PRIVATE IMPACT_TEST_VECTORS_DEFAULT="${IMPACT_TEST_VECTORS}")
    if(GTest_FOUND)
      target_link_libraries(test_table_fma PRIVATE GTest::gtest)
    else()
      target_compile_definitions(test_table_fma PRIVATE IMPACT_MINI_TEST)
    endif()
    add_test(NAME test_table_fma COMMAND test_table_fma)
    set_tests_properties(test_table_fma PROPERTIES ENVIRONMENT "IMPACT_TEST_VECTORS=${IMPACT_TEST_VECTORS}")
  endif()
  if(GTest_FOUND)
    message(STATUS "impact runtime tests: GoogleTest ${GTest_VERSION}")
  else()
    message(STATUS "impact runtime tests: GoogleTest not found, using the built-in mini test runner")
  endif()
  # check_file: the C++ reader's verdict on table files, one line each (tests/test_table_robustness.py).
  add_executable(check_file tests/check_file.cpp)
  target_link_libraries(check_file PRIVATE impact::table)
  target_compile_options(check_file PRIVATE ${IMPACT_WARNINGS})
  # The Python and C++ readers must refuse the same files: a few thousand mutated tables through both.
  set(IMPACT_PYTHON "" CACHE FILEPATH "Python with the impact package, for the reader agreement test")
  set(IMPACT_ROBUSTNESS_TEST "${CMAKE_CURRENT_SOURCE_DIR}/../tests/test_table_robustness.py")
  if(IMPACT_PYTHON AND EXISTS "${IMPACT_ROBUSTNESS_TEST}")
    add_test(NAME reader_agreement
             COMMAND ${IMPACT_PYTHON} -m pytest -q -p no:cacheprovider "${IMPACT_ROBUSTNESS_TEST}"
                     -k "python_and_cpp_readers_accept_and_refuse_the_same_files")
    set_tests_properties(reader_agreement PROPERTIES
                         ENVIRONMENT "IMPACT_CHECK_FILE=$<TARGET_FILE:check_file>"
                         FAIL_REGULAR_EXPRESSION "skipped|SKIPPED")
  endif()
  if(IMPACT_BUILD_EXAMPLES)
    add_test(NAME example_panda_loop COMMAND panda_loop ${IMPACT_TEST_VECTORS}/cont4.imptab 2000)
    set_tests_properties(example_panda_loop PROPERTIES PASS_REGULAR_EXPRESSION "RLS samples [1-9]")
  endif()
endif()
