nrt_add_test(eval_tests
  SOURCES
    baselines_test.cc
    metrics_test.cc
  LIBS nrt::eval opencv_imgproc
  LABELS unit)
