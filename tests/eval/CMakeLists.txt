nrt_add_test(eval_tests
  SOURCES
    baselines_test.cc
    metrics_test.cc
  LIBS nrt::eval opencv_imgproc
  LABELS unit)

nrt_add_test(eval_report_tests
  SOURCES eval_report_test.cc
  LIBS nrt_eval_cli
  LABELS unit)

# Runs the built tools; writes its data with the media writers.
nrt_add_test(eval_cli_tests
  SOURCES eval_cli_test.cc
  LIBS nrt::core nrt::editing opencv_imgproc nlohmann_json::nlohmann_json
  LABELS cli)
add_dependencies(eval_cli_tests nrt-eval nrt-overlay)
