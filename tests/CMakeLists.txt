include(GoogleTest)

# nrt_add_test(<name> SOURCES ... LIBS ... [LABELS ...])
# Each test binary is registered with CTest test by test.
function(nrt_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main nrt_warnings)
  target_compile_definitions(${name} PRIVATE
    NRT_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/bin"
    NRT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${ARG_LABELS}")
endfunction()

add_subdirectory(core)
