# The Python module: microgrid._core (module.cpp, pybind11) and the package microgrid
# (microgrid/__init__.py), both in <build>/python/microgrid, importable with
# PYTHONPATH=<build>/python. Debian's pybind11-dev, python3-dev and python3-numpy.
find_package(pybind11 2.10 CONFIG REQUIRED)

# NO_EXTRAS: no link-time optimisation (minutes of a 2-core build for a thin layer) and no strip.
pybind11_add_module(mg_python MODULE NO_EXTRAS module.cpp)
set_target_properties(mg_python PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/microgrid)
target_link_libraries(mg_python PRIVATE mg_cases)
# The generated default case (cases/default_case.h).
target_include_directories(mg_python PRIVATE ${CMAKE_BINARY_DIR}/generated)

# The package's Python files, copied when they change (so an edit reaches the build folder).
add_custom_target(mg_python_files ALL
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/microgrid/__init__.py
          ${CMAKE_BINARY_DIR}/python/microgrid/__init__.py
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/microgrid/__init__.py)
add_dependencies(mg_python_files mg_python)

if(MICROGRID_BUILD_TESTS)
  # pytest (Debian python3-pytest) on tests/python, with the interpreter the module was built for.
  add_test(NAME python_tests
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python)
  set_tests_properties(python_tests PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;MG_SOURCE_DIR=${CMAKE_SOURCE_DIR};MG_BUILD_DIR=${CMAKE_BINARY_DIR}"
    TIMEOUT 600)
endif()
