nrt_add_test(synth_tests
  SOURCES
    pattern_test.cc
    raster_test.cc
    renderer_test.cc
    scene_test.cc
  LIBS nrt::synth
  LABELS unit)
