# nrt-track: temporal tracking of a whole lattice through a shot.
nrt_add_tool(nrt-track
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_track.cc
  LIBS nrt::editing)
