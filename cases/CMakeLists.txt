# cases: the case schema (Protobuf), loading, validation and --set overrides, building and
# running a simulation, metrics, outputs, sweeps; the case library (*.pbtxt).
find_package(Protobuf REQUIRED)

# Both schemas in one small library: two generated compile units, compiled once.
add_library(mg_cases_proto STATIC case.proto sweep.proto)
# protoc writes case.pb.h next to nothing else, in generated/cases/, so that sources include
# "cases/case.pb.h" as they include every other header of this layer.
protobuf_generate(TARGET mg_cases_proto LANGUAGE cpp
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR}/generated/cases)
target_include_directories(mg_cases_proto PUBLIC ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(mg_cases_proto PUBLIC protobuf::libprotobuf)
# Generated code is not ours to warn about.
target_compile_options(mg_cases_proto PRIVATE -w)

# The embedded default case: cases/default.pbtxt as a raw string, regenerated when it changes.
set(default_case ${CMAKE_CURRENT_SOURCE_DIR}/default.pbtxt)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_case})
file(READ ${default_case} MG_DEFAULT_CASE_TEXT)
configure_file(default_case.h.in ${CMAKE_BINARY_DIR}/generated/cases/default_case.h @ONLY)

add_library(mg_cases STATIC
  json.cpp
  jobs.cpp
  case_loader.cpp
  shortening.cpp
  checker.cpp
  validate.cpp
  kinds.cpp
  kinds/bus.cpp
  kinds/line.cpp
  kinds/load.cpp
  kinds/source.cpp
  kinds/breaker.cpp
  kinds/transformer.cpp
  kinds/fault.cpp
  kinds/branch.cpp
  kinds/inverter.cpp
  kinds/outer_loop.cpp
  kinds/event.cpp
  kinds/window.cpp
  overrides.cpp
  metrics.cpp
  plots.cpp
  window_health.cpp
  health.cpp
  build.cpp
  run.cpp
  summary.cpp
  records.cpp
  outputs.cpp
  snapshot.cpp
  sweep.cpp
  sweep_plots.cpp
  inverter_params.cpp
  generate.cpp
  outer_loop_params.cpp
  decouple.cpp
)
target_include_directories(mg_cases PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(mg_cases PUBLIC mg_cases_proto mg_sync mg_inverters mg_network
  nlohmann_json::nlohmann_json)
