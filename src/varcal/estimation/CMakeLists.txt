set(FOLDER_NAME "estimation")
varcal_add_library(NAME varcal_estimation
  SRCS
    five_point.h five_point.cc
    relative_pose_ransac.h relative_pose_ransac.cc
    relative_pose.h relative_pose.cc
    relative_pose_steps.h relative_pose_steps.cc
    rogue_removal.h rogue_removal.cc
    degeneracy.h degeneracy.cc
    nelder_mead.h nelder_mead.cc
    pose_manifold.h trivedi_correspondence.h trivedi_cost.h
    trivedi_refinement.h trivedi_refinement.cc
    intrinsics_uncertainty.h intrinsics_uncertainty.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util Eigen3::Eigen Ceres::ceres Threads::Threads)
varcal_add_test(NAME five_point_test SRCS five_point_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME relative_pose_ransac_test SRCS relative_pose_ransac_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_benchmark(NAME relative_pose_ransac_benchmark SRCS relative_pose_ransac_benchmark.cc
  LINK_LIBS varcal_estimation benchmark::benchmark ${OpenCV_LIBS})
varcal_add_test(NAME relative_pose_test SRCS relative_pose_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME relative_pose_steps_test SRCS relative_pose_steps_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME rogue_removal_test SRCS rogue_removal_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME degeneracy_test SRCS degeneracy_test.cc
  LINK_LIBS varcal_estimation varcal_testing ${OpenCV_LIBS})
varcal_add_test(NAME nelder_mead_test SRCS nelder_mead_test.cc LINK_LIBS varcal_estimation)
varcal_add_test(NAME pose_manifold_test SRCS pose_manifold_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME trivedi_cost_test SRCS trivedi_cost_test.cc LINK_LIBS varcal_estimation)
# Accuracy, consistency and speed against OpenCV on simulated pairs (a program, not a test).
varcal_add_benchmark(NAME relative_pose_bench SRCS relative_pose_bench.cc
  LINK_LIBS varcal_estimation varcal_testing ${OpenCV_LIBS})
varcal_add_test(NAME intrinsics_uncertainty_test SRCS intrinsics_uncertainty_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
