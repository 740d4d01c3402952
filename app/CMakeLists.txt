# The `microgrid` command line (build/bin/microgrid).
add_executable(microgrid main.cpp)
target_link_libraries(microgrid PRIVATE mg_cases)
