# The live view's server (docs/live-view.md): HTTP and WebSocket with Boost.Beast on the
# daemon's io_context, and the page (assets/) built into the library as byte arrays.
find_package(Boost 1.74 REQUIRED)

set(_assets index.html app.js style.css)
set(_asset_paths "")
foreach(_a IN LISTS _assets)
  list(APPEND _asset_paths ${CMAKE_CURRENT_SOURCE_DIR}/assets/${_a})
endforeach()
string(REPLACE ";" "," _asset_list "${_assets}")  # one shell word
set(_generated ${CMAKE_CURRENT_BINARY_DIR}/web_assets_data.cpp)
add_custom_command(
  OUTPUT ${_generated}
  COMMAND ${CMAKE_COMMAND} -DASSET_DIR=${CMAKE_CURRENT_SOURCE_DIR}/assets
          -DASSETS=${_asset_list} -DOUTPUT=${_generated}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${_asset_paths} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the live view's page"
  VERBATIM)

add_library(flockd_web STATIC web_server.cpp web_assets.cpp ${_generated})
target_link_libraries(flockd_web
  PUBLIC flockd_base nlohmann_json::nlohmann_json Boost::headers
  PRIVATE spdlog::spdlog)
