cmake_minimum_required(VERSION 3.22)
project(microgrid VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the simulator is useless at -O0 and CI measures nothing at -O0 either.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MICROGRID_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MICROGRID_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)
option(MICROGRID_NATIVE "Tune for the build machine (-march=native); off keeps binaries portable" OFF)
option(MICROGRID_SANITIZE "ASan + UBSan build (scripts/sanitize.sh, in build-asan/)" OFF)
option(MICROGRID_FUZZ "libFuzzer targets in fuzz/ (clang; scripts/fuzz.sh, in build-fuzz/)" OFF)
option(MICROGRID_TSAN "ThreadSanitizer build (scripts/tsan.sh, in build-tsan/)" OFF)
# The Python module (python/, docs/python.md); off in the sanitizer and fuzz builds (a sanitized
# extension would need its runtime preloaded into the interpreter).
if(MICROGRID_SANITIZE OR MICROGRID_TSAN OR MICROGRID_FUZZ)
  set(mg_python_default OFF)
else()
  set(mg_python_default ON)
endif()
option(MICROGRID_BUILD_PYTHON "Build the Python module into <build>/python/microgrid" ${mg_python_default})

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# -O2, never fast-math: NaN checks and bit-reproducibility across thread counts depend on it.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
add_compile_options(-Wall -Wextra -Wno-unused-parameter -fno-fast-math)
# No fused multiply-add contraction, anywhere: a * b + c rounded twice, as written. With it the
# compiler may fuse where the target has FMA (-march=native, the AVX2 lane kernels' siblings on
# another compiler), and the bits would depend on the instruction set and the compiler's choices;
# without it the SSE2 and AVX2 lane kernels of the inverter bank give the same bits (their loops
# are element-wise), as do -march=native builds and the portable one.
add_compile_options(-ffp-contract=off)
if(MICROGRID_NATIVE)
  add_compile_options(-march=native)
endif()
if(MICROGRID_TSAN AND (MICROGRID_SANITIZE OR MICROGRID_FUZZ))
  # TSan's shadow memory and ASan's cannot share one process.
  message(FATAL_ERROR "MICROGRID_TSAN cannot be combined with MICROGRID_SANITIZE or MICROGRID_FUZZ "
                      "(ASan): use a separate build folder for each")
endif()
if(MICROGRID_TSAN)
  # Every library instrumented; protobuf, KLU and the C++ runtime from Debian are not: their own
  # accesses go unchecked, and synchronisation TSan cannot see inside them would need a
  # suppression (scripts/tsan.sh says where).
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(MICROGRID_SANITIZE OR MICROGRID_FUZZ)
  # Every library instrumented; protobuf, KLU and the C++ runtime from Debian are not (fine).
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MICROGRID_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MICROGRID_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage for libFuzzer in every library
endif()

if(MICROGRID_BUILD_PYTHON)
  # The libraries go into the extension module (a shared object): position-independent code.
  # Hidden visibility and no semantic interposition let the compiler call the libraries' own
  # functions and reach their data directly, as in position-independent executables (no
  # arithmetic changes: the same bits); the module exports only its PyInit function.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  set(CMAKE_CXX_VISIBILITY_PRESET hidden)
  set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
  add_compile_options(-fno-semantic-interposition)
  # Debian's interpreter, the one python3-numpy and python3-pytest are installed for (not a
  # pyenv or virtualenv python3 earlier on PATH); -DPython_EXECUTABLE=... chooses another.
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(KLU REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)  # Debian nlohmann-json3-dev (CMake config)
find_package(CLI11 2.1 REQUIRED)           # Debian libcli11-dev (CMake config)

add_subdirectory(core)
add_subdirectory(network)
add_subdirectory(inverters)
add_subdirectory(sync)
add_subdirectory(cases)
add_subdirectory(app)
if(MICROGRID_BUILD_TESTS)
  enable_testing()
endif()
if(MICROGRID_BUILD_PYTHON)
  add_subdirectory(python)
endif()

add_subdirectory(fuzz)  # the seed folders always; the libFuzzer targets with MICROGRID_FUZZ
if(MICROGRID_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(MICROGRID_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
