# nrt-overlay: draws a lattice over a video in the paper's colours.
nrt_add_tool(nrt-overlay
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_overlay.cc
  LIBS nrt::editing nlohmann_json::nlohmann_json)
