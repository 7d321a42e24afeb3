# nrt-synth: synthetic dynamic near-regular-texture shots with exact ground truth.
nrt_add_tool(nrt-synth
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_synth.cc
  LIBS nrt::synth nrt::editing nlohmann_json::nlohmann_json)
