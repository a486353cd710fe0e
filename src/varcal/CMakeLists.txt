# Modules from the bottom layer up: util -> geometry -> features -> matching -> estimation ->
# pipeline -> fusion, consistency -> colmap_io -> controllers (-> plugin); plot beside them.
add_subdirectory(util)
add_subdirectory(testing)
add_subdirectory(geometry)
add_subdirectory(features)
add_subdirectory(matching)
add_subdirectory(estimation)
add_subdirectory(pipeline)
add_subdirectory(fusion)
add_subdirectory(consistency)
add_subdirectory(plot)
add_subdirectory(colmap_io)
add_subdirectory(controllers)
