# The `microgrid` command line (build/bin/microgrid): its options (cli.cpp, CLI11; a library so
# tests/app can check the parsed values) and the commands (main.cpp).
add_library(mg_app_cli STATIC cli.cpp)
target_link_libraries(mg_app_cli PUBLIC mg_cases PRIVATE CLI11::CLI11)
add_executable(microgrid main.cpp)
target_link_libraries(microgrid PRIVATE mg_app_cli mg_cases)
