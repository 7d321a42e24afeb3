# nrt-superimpose: text on tracked lattices.
if(NOT TARGET nrt_editing_session)
  add_library(nrt_editing_session STATIC ${CMAKE_CURRENT_LIST_DIR}/editing_session.cc)
  target_link_libraries(nrt_editing_session
    PUBLIC nrt_cli_common nrt::editing PRIVATE nlohmann_json::nlohmann_json nrt_warnings)
endif()
nrt_add_tool(nrt-superimpose
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_superimpose.cc
  LIBS nrt_editing_session nrt::editing)
