# Goldens of every shipped case, sweep and decoupling study, and the doc tables made from them
# (goldens.h). The tests and golden_tool drive the built `microgrid` binary, as users do.
add_library(mg_goldens STATIC goldens.cpp)
target_include_directories(mg_goldens PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(mg_goldens PUBLIC nlohmann_json::nlohmann_json)
set(golden_paths MICROGRID_BIN="$<TARGET_FILE:microgrid>" MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(golden_tests golden_test.cpp)
target_link_libraries(golden_tests PRIVATE mg_goldens GTest::gtest_main)
target_compile_definitions(golden_tests PRIVATE ${golden_paths})
add_dependencies(golden_tests microgrid)
gtest_discover_tests(golden_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# scripts/goldens.sh: rewrites the goldens and the doc tables.
add_executable(golden_tool golden_tool.cpp)
target_link_libraries(golden_tool PRIVATE mg_goldens)
target_compile_definitions(golden_tool PRIVATE ${golden_paths})
add_dependencies(golden_tool microgrid)
