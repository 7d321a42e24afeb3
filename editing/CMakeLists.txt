# nrt::editing — deformation fields, lighting, compositing, text, and media I/O (libav, OIIO).
# Sources are listed here as the module grows.
set(NRT_EDITING_SOURCES)
file(GLOB NRT_EDITING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(NRT_EDITING_SOURCES)
  add_library(nrt_editing ${NRT_EDITING_SOURCES})
else()
  add_library(nrt_editing INTERFACE)
endif()
