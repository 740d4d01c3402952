include(GoogleTest)
add_subdirectory(core)
add_subdirectory(network)
