# nrt-eval: metrics, OpenCV baselines, the synthetic suite runner.
nrt_add_tool(nrt-eval
  SOURCES
    ${CMAKE_CURRENT_LIST_DIR}/nrt_eval.cc
    ${CMAKE_CURRENT_LIST_DIR}/eval_report.cc
    ${CMAKE_CURRENT_LIST_DIR}/eval_runs.cc
    ${CMAKE_CURRENT_LIST_DIR}/eval_suite.cc
  LIBS nrt::eval nrt::editing nlohmann_json::nlohmann_json)
