# Modules from the bottom layer up: util -> geometry -> estimation -> colmap_io (-> plugin).
add_subdirectory(util)
add_subdirectory(testing)
add_subdirectory(geometry)
add_subdirectory(features)
add_subdirectory(matching)
add_subdirectory(estimation)
add_subdirectory(pipeline)
add_subdirectory(colmap_io)
