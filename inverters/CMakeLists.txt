# inverters: the three-phase GFM inverter bank (bridge, filter, dc link, sampling, inner
# controllers SMC/SSMC/DM/CM/PI, current limit, precision-region monitor).
add_library(mg_inverters STATIC
  inverter.cpp
  inverter_bank.cpp
  small_network.cpp
)
target_include_directories(mg_inverters PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(mg_inverters PUBLIC mg_network mg_core Eigen3::Eigen)
# `#pragma omp simd` on the bank's lane loops (vectorisation only, no OpenMP runtime): the loops
# are element-wise, so vector width never changes a result.
target_compile_options(mg_inverters PRIVATE -fopenmp-simd)
