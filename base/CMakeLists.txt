# Vocabulary shared by every layer: result values. Header-only.
add_library(flockd_base INTERFACE)
target_include_directories(flockd_base INTERFACE ${PROJECT_SOURCE_DIR})
