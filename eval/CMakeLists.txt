# nrt::eval — tracking metrics against ground truth and OpenCV optical-flow baselines.
add_library(nrt_eval
  baselines.cc
  metrics.cc
)
add_library(nrt::eval ALIAS nrt_eval)
target_link_libraries(nrt_eval
  PUBLIC nrt::core opencv_video
  PRIVATE nrt_warnings)
