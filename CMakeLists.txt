cmake_minimum_required(VERSION 3.20)
project(commfield VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(COMMFIELD_PYTHON "Build the pybind11 module commfield._core" OFF)
option(COMMFIELD_TESTS "Build the C++ unit tests (ctest)" OFF)
option(COMMFIELD_BENCH "Build the C++ benchmark executable" OFF)
option(COMMFIELD_NATIVE "Optimise for this machine's CPU (-march=native)" ON)
option(COMMFIELD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

# --- dependencies: Debian's packages -------------------------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)  # Debian's libnlopt-cxx-dev provides NLopt::nlopt_cxx
if(TARGET NLopt::nlopt_cxx)
  set(COMMFIELD_NLOPT NLopt::nlopt_cxx)
else()
  set(COMMFIELD_NLOPT NLopt::nlopt)
endif()
find_package(OpenMP REQUIRED COMPONENTS CXX)
# SuiteSparse 5 (Debian 12) ships no CMake config: locate CHOLMOD by hand.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
# OpenBLAS (OpenMP build) behind Eigen's products and for LAPACK's Cholesky routines.
find_library(OPENBLAS_LIBRARY openblas REQUIRED)

# GCC 12 reports false maybe-uninitialized warnings inside its own AVX-512 intrinsics (Eigen).
set(COMMFIELD_WARNINGS -Wall -Wextra -Wpedantic -Wno-maybe-uninitialized)
set(COMMFIELD_SANITIZER_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)

# --- the numeric core ------------------------------------------------------------------
file(GLOB COMMFIELD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp)
add_library(commfield_core STATIC ${COMMFIELD_CORE_SOURCES})
target_include_directories(commfield_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
target_include_directories(commfield_core SYSTEM PUBLIC ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(commfield_core PUBLIC Eigen3::Eigen ${COMMFIELD_NLOPT} OpenMP::OpenMP_CXX
                      ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY} ${OPENBLAS_LIBRARY})
target_compile_definitions(commfield_core PUBLIC EIGEN_USE_BLAS)
target_compile_options(commfield_core PRIVATE ${COMMFIELD_WARNINGS})
if(COMMFIELD_NATIVE)
  target_compile_options(commfield_core PUBLIC -march=native)
endif()
if(COMMFIELD_SANITIZE)
  target_compile_options(commfield_core PUBLIC ${COMMFIELD_SANITIZER_FLAGS})
  target_link_options(commfield_core PUBLIC ${COMMFIELD_SANITIZER_FLAGS})
endif()

# --- Python module -------------------------------------------------------------------------
if(COMMFIELD_PYTHON)
  find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB COMMFIELD_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
  # NO_EXTRAS: no link-time optimisation (the bindings hold no numerics; LTO only slowed
  # the link) and no strip.
  pybind11_add_module(_core NO_EXTRAS ${COMMFIELD_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE commfield_core)
  target_compile_options(_core PRIVATE ${COMMFIELD_WARNINGS})
  # pybind11's and Eigen's headers parsed once for the eleven binding files, not in each.
  target_precompile_headers(_core PRIVATE <pybind11/pybind11.h> <pybind11/eigen.h>
                            <pybind11/stl.h> <pybind11/numpy.h> <Eigen/Dense>)
  target_compile_definitions(_core PRIVATE COMMFIELD_VERSION="${PROJECT_VERSION}")
  install(TARGETS _core LIBRARY DESTINATION commfield)
endif()

# --- C++ tests (GoogleTest through ctest) ---------------------------------------------------
if(COMMFIELD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB COMMFIELD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/test_*.cpp)
  add_executable(commfield_tests ${COMMFIELD_TEST_SOURCES})
  # cpp/src: the tests of private headers (lapack.hpp)
  target_include_directories(commfield_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp
                                                    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
  target_link_libraries(commfield_tests PRIVATE commfield_core GTest::gtest_main)
  target_compile_options(commfield_tests PRIVATE ${COMMFIELD_WARNINGS})
  # GoogleTest's and Eigen's headers parsed once for the test files, not in each.
  target_precompile_headers(commfield_tests PRIVATE <gtest/gtest.h> <Eigen/Dense> <random>)
  # Idle OpenMP threads sleep: ctest runs two test processes on two cores.
  gtest_discover_tests(commfield_tests DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
endif()

# --- C++ benchmark (Google Benchmark) ---------------------------------------------------------
file(GLOB COMMFIELD_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
if(COMMFIELD_BENCH AND COMMFIELD_BENCH_SOURCES)
  find_package(benchmark REQUIRED)
  add_executable(commfield_bench ${COMMFIELD_BENCH_SOURCES})
  target_link_libraries(commfield_bench PRIVATE commfield_core benchmark::benchmark)
endif()
