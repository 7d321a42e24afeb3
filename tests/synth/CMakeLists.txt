nrt_add_test(synth_tests
  SOURCES
    pattern_test.cc
    raster_test.cc
    renderer_test.cc
    scene_test.cc
  LIBS nrt::synth
  LABELS unit)

nrt_add_test(synth_cli_tests
  SOURCES nrt_synth_test.cc
  LIBS nrt::core
  LABELS cli)
if(TARGET nrt-synth)
  add_dependencies(synth_cli_tests nrt-synth)
endif()
