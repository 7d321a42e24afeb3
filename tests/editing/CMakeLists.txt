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
  LIBS nrt::editing OpenImageIO::OpenImageIO
  LABELS unit)
