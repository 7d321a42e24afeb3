nrt_add_test(editing_tests
  SOURCES
    exr_writer_test.cc
    frame_pattern_test.cc
    image_io_test.cc
    image_sequence_test.cc
    libav_util_test.cc
    open_frame_source_test.cc
    text_render_test.cc
    video_reader_test.cc
    video_writer_test.cc
  LIBS nrt::editing OpenImageIO::OpenImageIO OpenEXR::OpenEXR
  LABELS unit)

# The editing stage: deformation fields, lighting, smoothing, compositing, text.
nrt_add_test(editing_stage_tests
  SOURCES
    compositor_test.cc
    deformation_field_test.cc
    field_smoothing_test.cc
    lattice_texture_test.cc
    lighting_field_test.cc
    patch_editor_test.cc
    tile_blur_test.cc
  LIBS nrt::editing nrt::synth OpenImageIO::OpenImageIO
  LABELS unit)
# The editing tools and their acceptance on reduced nrt-synth shots.
nrt_add_test(editing_accuracy_tests
  SOURCES editing_accuracy_test.cc
  LIBS nrt::editing
  LABELS accuracy)
add_dependencies(editing_accuracy_tests nrt-synth nrt-replace)
nrt_add_test(editing_tools_tests
  SOURCES editing_tools_test.cc
  LIBS nrt::editing OpenImageIO::OpenImageIO
  LABELS cli)
add_dependencies(editing_tools_tests nrt-synth nrt-replace nrt-superimpose nrt-track)
