include(GoogleTest)

# nrt_add_test(<name> SOURCES ... LIBS ... [LABELS ...])
# Each GoogleTest case becomes one CTest test. Labels: "unit" (fast, always), "accuracy"
# (reduced accuracy suite with floors, runs in CI), "cli" (runs the built tools).
function(nrt_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main nrt_warnings)
  target_compile_definitions(${name} PRIVATE
    NRT_TOOLS_DIR="${CMAKE_BINARY_DIR}/bin"
    NRT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()

# One folder per module; each is added once it has tests.
foreach(module IN ITEMS core editing synth eval cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# The reduced accuracy suite with floors (tests/accuracy/floors.txt): renders short shots with
# the built tools and checks detection and tracking against them.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  add_test(NAME AccuracyFloors
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/accuracy/accuracy_check.sh
            ${CMAKE_BINARY_DIR}/bin ${CMAKE_BINARY_DIR}/accuracy)
  set_tests_properties(AccuracyFloors PROPERTIES LABELS accuracy TIMEOUT 900)
endif()
