# The tools' shared command-line layer (cli/common).
nrt_add_test(cli_common_tests
  SOURCES tool_test.cc options_json_test.cc
  LIBS nrt_cli_common
  LABELS unit)
