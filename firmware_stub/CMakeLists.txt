add_subdirectory(acoustics)
add_subdirectory(tools)
