# Command-line tools: one executable per tool in build/bin.
add_library(nrt_cli_common STATIC common/tool.cc common/options_json.cc)
target_link_libraries(nrt_cli_common
  PUBLIC nrt::core CLI11::CLI11 nlohmann_json::nlohmann_json PRIVATE nrt_warnings)
target_compile_definitions(nrt_cli_common PRIVATE
  NRT_SOURCE_PRESET_DIR="${PROJECT_SOURCE_DIR}/presets")

# nrt_add_tool(<name> SOURCES ... LIBS ...)
function(nrt_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE nrt_cli_common ${ARG_LIBS} nrt_warnings)
endfunction()

# Each tool describes itself in cli/<tool>.cmake.
file(GLOB NRT_TOOL_FRAGMENTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
list(SORT NRT_TOOL_FRAGMENTS)
foreach(fragment IN LISTS NRT_TOOL_FRAGMENTS)
  include(${fragment})
endforeach()
