# sync: outer loops producing the voltage reference (E, w, theta): power measurement, droop, VSM,
# isochronous mode, secondary restoration, SRF-PLL and synchroniser, and the OuterLoops element
# that drives a GfmTarget (the inverter bank, or the ideal-source stand-in).
add_library(mg_sync STATIC
  power_meter.cpp
  droop.cpp
  vsm.cpp
  isochronous.cpp
  secondary.cpp
  pll.cpp
  synchroniser.cpp
  ideal_gfm.cpp
  outer_loops.cpp
  inverter_bank_target.cpp
  load_flow.cpp
)
target_include_directories(mg_sync PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(mg_sync PUBLIC mg_inverters mg_network mg_core)
