# A short program using the public headers (see track_example.cc).
add_executable(nrt-track-example track_example.cc)
target_link_libraries(nrt-track-example PRIVATE nrt::core nrt::editing nrt_warnings)
