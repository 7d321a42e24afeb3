# nrt::synth — the synthetic benchmark renderer with exact ground truth. OpenCV + nrt::core only.
add_library(nrt_synth
  pattern.cc
  raster.cc
  renderer.cc
  scene.cc
)
add_library(nrt::synth ALIAS nrt_synth)
target_include_directories(nrt_synth PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nrt_synth PUBLIC nrt::core opencv_core opencv_imgproc PRIVATE nrt_warnings)
