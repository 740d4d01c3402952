# core: time base, multi-rate tasks, discrete filters, recorder, errors. No power-system words.
add_library(mg_core STATIC
  format.cpp
  filters.cpp
  recorder.cpp
  emergency.cpp
  tasks.cpp
  comtrade.cpp
)
# Includes read "core/filters.h"; relative to this folder so it also works from another top level.
target_include_directories(mg_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(mg_core PUBLIC cxx_std_20)
target_link_libraries(mg_core PUBLIC Eigen3::Eigen)
