add_subdirectory(varcal)
