# nrt-detect: lattice detection in one frame from one marked texton.
nrt_add_tool(nrt-detect
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_detect.cc
  LIBS nrt::editing)
