nrt_add_test(core_tests
  SOURCES
    atomic_file_test.cc
    belief_propagation_test.cc
    color_test.cc
    crease_crossing_test.cc
    curved_warp_test.cc
    global_motion_test.cc
    image_pyramid_test.cc
    lattice_detector_test.cc
    lattice_io_test.cc
    lattice_mrf_test.cc
    lattice_point_tracking_test.cc
    lattice_prediction_test.cc
    lattice_test.cc
    lattice_tracker_test.cc
    local_motion_test.cc
    mesh_align_test.cc
    normal_equations_test.cc
    order_statistics_test.cc
    particle_filter_test.cc
    patch_match_test.cc
    template_pca_test.cc
    texton_geometry_test.cc
    texton_kinds_test.cc
    tracking_image_test.cc
  LIBS nrt::core
  LABELS unit)
