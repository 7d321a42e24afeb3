# nrt-eval: metrics, OpenCV baselines, the synthetic suite runner. The modes live in a small
# library so tests can call them directly.
add_library(nrt_eval_cli STATIC
  ${CMAKE_CURRENT_LIST_DIR}/eval_report.cc
  ${CMAKE_CURRENT_LIST_DIR}/eval_runs.cc
  ${CMAKE_CURRENT_LIST_DIR}/eval_suite.cc)
target_link_libraries(nrt_eval_cli
  PUBLIC nrt::eval nlohmann_json::nlohmann_json
  PRIVATE nrt::editing nrt_cli_common nrt_warnings)

nrt_add_tool(nrt-eval
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/nrt_eval.cc
  LIBS nrt_eval_cli)
