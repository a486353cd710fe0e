set(FOLDER_NAME "features")
# Harris corners (docs/method.md section 1). OpenCV is used inside the .cc files only (image I/O,
# resizing, blur of the synthetic images); the headers expose Eigen and our own types.
varcal_add_library(NAME varcal_features
  SRCS
    image.h image.cc
    harris_detector.h harris_detector.cc harris_kernels.inc
    synthetic_image.h synthetic_image.cc
  PUBLIC_LINK_LIBS varcal_util Eigen3::Eigen
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)
varcal_add_test(NAME image_test SRCS image_test.cc
  LINK_LIBS varcal_features varcal_testing opencv_core opencv_imgcodecs)
varcal_add_test(NAME harris_detector_test SRCS harris_detector_test.cc
  LINK_LIBS varcal_features varcal_testing ${OpenCV_LIBS})
# Speed against cv::cornerHarris and accuracy on synthetic corners (a program, not a test).
varcal_add_benchmark(NAME harris_benchmark SRCS harris_benchmark.cc
  LINK_LIBS varcal_features varcal_testing benchmark::benchmark ${OpenCV_LIBS})
