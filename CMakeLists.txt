cmake_minimum_required(VERSION 3.18)
project(facetensor VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)
# Dense products and eigen-decompositions go to OpenBLAS (BLAS + LAPACK):
# about 10x Eigen's own kernels at the sizes of a face data set.
find_library(OPENBLAS_LIBRARY NAMES openblas REQUIRED)
# Sparse Cholesky for non-rigid registration: CHOLMOD's supernodal factorisation (SuiteSparse),
# about 10x Eigen's simplicial one on a 9,409-vertex template (its blocks go to BLAS).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY NAMES cholmod REQUIRED)

add_subdirectory(native)

# The C++ tests (native/tests, doctest): built by `cmake --build build --target facetensor_tests`
# (not by the add-on's build), run by ctest; `make test-cpp` does both.
option(FACETENSOR_BUILD_TESTS "Define the C++ test target (needs doctest)" ON)
if(FACETENSOR_BUILD_TESTS)
  find_package(doctest QUIET)
  if(doctest_FOUND)
    enable_testing()
    add_subdirectory(native/tests)
  else()
    message(STATUS "doctest not found: no C++ test target (Debian: apt install doctest-dev)")
  endif()
endif()
