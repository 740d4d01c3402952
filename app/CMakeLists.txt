add_executable(microgrid main.cpp)
target_link_libraries(microgrid PRIVATE mg_network)
