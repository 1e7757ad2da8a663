cmake_minimum_required(VERSION 3.18)
project(neurospike LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(NEUROSPIKE_WERROR "Treat warnings in neurospike's own code as errors" OFF)
option(NEUROSPIKE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(NEUROSPIKE_GENERAL_PATH "Use the general flow kernels for every plant (no fused small-plant kernels)" OFF)
option(NEUROSPIKE_BUILD_TESTS "Build the C++ tests (pyproject.toml turns them off for the wheel)" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
# LAPACK for the block decomposition's Schur form, reordering and Sylvester solves (blocks.cpp).
find_package(LAPACK REQUIRED)

# The engine: a static, position-independent library with hidden symbols, linked both into
# the Python module and into the C++ tests so that both exercise the same code. The sources
# the general-path switch changes (the flow kernels) are kept apart, so that the tests can link
# a second engine with the general kernels without compiling the rest twice.
set(NEUROSPIKE_KERNEL_SOURCES
  cpp/src/flow.cpp
  cpp/src/flow_taylor.cpp
)
set(NEUROSPIKE_SOURCES
  cpp/src/system.cpp
  cpp/src/balance.cpp
  cpp/src/roots.cpp
  cpp/src/flow_split.cpp
  cpp/src/flow_modal.cpp
  cpp/src/flow_block.cpp
  cpp/src/flow_block_setup.cpp
  cpp/src/modal.cpp
  cpp/src/decompositions.cpp
  cpp/src/monitor.cpp
  cpp/src/blocks.cpp
  cpp/src/simulator.cpp
  cpp/src/sample.cpp
  cpp/src/batch.cpp
  cpp/src/random_signal.cpp
)

function(neurospike_engine_target target)
  target_include_directories(${target} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
  target_link_libraries(${target} PUBLIC Eigen3::Eigen Threads::Threads PRIVATE LAPACK::LAPACK)
  set_target_properties(${target} PROPERTIES
    POSITION_INDEPENDENT_CODE ON
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wconversion -Wshadow
    $<$<BOOL:${NEUROSPIKE_WERROR}>:-Werror>)
  if(NEUROSPIKE_SANITIZE)
    target_compile_options(${target} PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer
      -fno-sanitize-recover=all)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
endfunction()

add_library(neurospike_common OBJECT ${NEUROSPIKE_SOURCES})
neurospike_engine_target(neurospike_common)
add_library(neurospike_core STATIC ${NEUROSPIKE_KERNEL_SOURCES} $<TARGET_OBJECTS:neurospike_common>)
neurospike_engine_target(neurospike_core)
if(NEUROSPIKE_GENERAL_PATH)
  target_compile_definitions(neurospike_core PRIVATE NEUROSPIKE_GENERAL_PATH)
endif()

if(DEFINED SKBUILD)
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(neurospike_cpp
    cpp/bindings/module.cpp
    cpp/bindings/bind_system.cpp
    cpp/bindings/bind_simulator.cpp
    cpp/bindings/bind_batch.cpp
    cpp/bindings/bind_blocks.cpp
  )
  target_link_libraries(neurospike_cpp PRIVATE neurospike_core)
  target_compile_options(neurospike_cpp PRIVATE -Wall -Wextra)
  target_compile_definitions(neurospike_cpp PRIVATE NEUROSPIKE_VERSION="${PROJECT_VERSION}")
  install(TARGETS neurospike_cpp DESTINATION .)
  install(DIRECTORY python/neurospike_cpp-stubs DESTINATION .)
endif()
# The tests may be built in the same tree as the Python module (tools/setup.sh --test does, so
# that CI compiles the engine once for both); they are never installed.
if(NEUROSPIKE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  # The tests are compiled once and linked twice: against the engine, and against the engine
  # with the general flow kernels for every plant (the fused small-plant kernels must give the
  # same bits, and the general ones must pass every test on their own).
  add_library(neurospike_test_objects OBJECT
    tests/cpp/test_roots.cpp
    tests/cpp/test_flow.cpp
    tests/cpp/test_simulator.cpp
    tests/cpp/test_geometry.cpp
    tests/cpp/test_batch.cpp
    tests/cpp/test_modal.cpp
    tests/cpp/test_blocks.cpp
    tests/cpp/test_block_flow.cpp
  )
  target_link_libraries(neurospike_test_objects PRIVATE neurospike_core GTest::gtest)
  target_compile_options(neurospike_test_objects PRIVATE -Wall -Wextra $<$<BOOL:${NEUROSPIKE_WERROR}>:-Werror>)
  add_library(neurospike_core_general STATIC ${NEUROSPIKE_KERNEL_SOURCES} $<TARGET_OBJECTS:neurospike_common>)
  neurospike_engine_target(neurospike_core_general)
  target_compile_definitions(neurospike_core_general PRIVATE NEUROSPIKE_GENERAL_PATH)
  add_executable(neurospike_tests $<TARGET_OBJECTS:neurospike_test_objects>)
  target_link_libraries(neurospike_tests PRIVATE neurospike_core GTest::gtest GTest::gtest_main)
  add_executable(neurospike_tests_general $<TARGET_OBJECTS:neurospike_test_objects>)
  target_link_libraries(neurospike_tests_general PRIVATE neurospike_core_general GTest::gtest GTest::gtest_main)
  # The set-up cost of the block decomposition against dgeev and the modal basis; a benchmark,
  # so built only on request: cmake --build build/ctest --target bench_blocks
  add_executable(bench_blocks EXCLUDE_FROM_ALL tools/bench_blocks.cpp)
  target_link_libraries(bench_blocks PRIVATE neurospike_core LAPACK::LAPACK)
  include(GoogleTest)
  gtest_discover_tests(neurospike_tests DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(neurospike_tests_general DISCOVERY_TIMEOUT 60 TEST_PREFIX general_path.)
endif()
