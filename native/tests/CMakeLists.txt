# The C++ tests (doctest): the core's functions directly, bound or not. One file per stage.
add_executable(facetensor_tests EXCLUDE_FROM_ALL
  main.cpp
  test_core.cpp
  test_io.cpp
  test_preprocess.cpp
  test_register.cpp
  test_synthesise.cpp
  test_reconstruct.cpp
  test_model.cpp
)
target_link_libraries(facetensor_tests PRIVATE facetensor_core doctest::doctest)
target_compile_options(facetensor_tests PRIVATE -Wall -Wextra)
# One ctest test per test case, listed from the built binary when ctest runs.
include(doctest)
doctest_discover_tests(facetensor_tests)
