# nrt::editing — deformation fields, lighting, compositing, text, and media I/O (libav, OIIO).
# libav and OpenImageIO are private: their types never appear in editing's public headers.
add_library(nrt_editing
  compositor.cc
  deformation_field.cc
  field_smoothing.cc
  lattice_texture.cc
  lighting_field.cc
  patch_editor.cc
  seen_layers.cc
  exr_writer.cc
  frame_pattern.cc
  image_io.cc
  image_sequence.cc
  libav_util.cc
  open_frame_source.cc
  text_render.cc
  timecode.cc
  tile_blur.cc
  video_reader.cc
  video_writer.cc
)
add_library(nrt::editing ALIAS nrt_editing)
# Row loops on 8-float vectors passed by value between always-inlined helpers (editing/float8.h).
set_source_files_properties(compositor.cc PROPERTIES COMPILE_OPTIONS "-Wno-psabi")
target_include_directories(nrt_editing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nrt_editing
  PUBLIC nrt::core
  PRIVATE OpenImageIO::OpenImageIO OpenEXR::OpenEXR PkgConfig::LIBAV nrt_warnings)
