# nrt::core — the tracking core. Depends on OpenCV and Eigen only (nlohmann-json, header-only,
# is a private detail of the lattice reader and writer and does not appear in public headers).
add_library(nrt_core
  atomic_file.cc
  belief_propagation.cc
  image_pyramid.cc
  mesh_align.cc
  order_statistics.cc
  normal_equations.cc
  particle_filter.cc
  patch_match.cc
  texton_geometry.cc
  texton_mesh.cc
  color.cc
  crease_crossing.cc
  fold_mirror.cc
  curved_warp.cc
  frame_source.cc
  global_motion.cc
  lattice.cc
  lattice_detector.cc
  texton_kinds.cc
  outline_fit.cc
  lattice_io.cc
  lattice_mrf.cc
  lattice_point_tracking.cc
  lattice_overlay.cc
  lattice_prediction.cc
  local_motion.cc
  lattice_tracker.cc
  status.cc
  template_pca.cc
  tracking_image.cc
)
add_library(nrt::core ALIAS nrt_core)
target_include_directories(nrt_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nrt_core
  PUBLIC opencv_core opencv_imgproc Eigen3::Eigen Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json nrt_warnings)
