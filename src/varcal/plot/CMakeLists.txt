set(FOLDER_NAME "plot")
# PNG plots for reports (OpenCV drawing, privately).
varcal_add_library(NAME varcal_plot
  SRCS plot.h plot.cc image_overlay.h image_overlay.cc
  PUBLIC_LINK_LIBS varcal_features varcal_util
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_imgcodecs)
varcal_add_test(NAME plot_test SRCS plot_test.cc
  LINK_LIBS varcal_plot varcal_testing opencv_core opencv_imgcodecs)
varcal_add_test(NAME image_overlay_test SRCS image_overlay_test.cc
  LINK_LIBS varcal_plot varcal_testing opencv_core opencv_imgcodecs)
