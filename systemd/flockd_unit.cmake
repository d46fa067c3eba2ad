# Renders flockd.service.in with the paths the unit runs from. Two ways in:
#   include(flockd_unit.cmake) then
#     flockd_render_unit(<output file> <bindir> <sysconfdir> <docdir>)
#   (the install step, from systemd/CMakeLists.txt, with the install-time prefix), or
#   cmake -DOUT=<file> -DBINDIR=<dir> -DSYSCONFDIR=<dir> -DDOCDIR=<dir> -P flockd_unit.cmake
#   (tests/systemd: a unit whose ExecStart is the build tree's flockd).
# Every @VAR@ of the template must be one of the three below: a leftover is an error.

set(_FLOCKD_UNIT_IN "${CMAKE_CURRENT_LIST_DIR}/flockd.service.in")

function(flockd_render_unit out bindir sysconfdir docdir)
  set(FLOCKD_BINDIR "${bindir}")
  set(FLOCKD_SYSCONFDIR "${sysconfdir}")
  set(FLOCKD_DOCDIR "${docdir}")
  file(READ "${_FLOCKD_UNIT_IN}" text)
  string(CONFIGURE "${text}" text @ONLY)
  if(text MATCHES "@[A-Za-z_]+@")
    message(FATAL_ERROR "flockd.service.in: unknown placeholder ${CMAKE_MATCH_0}")
  endif()
  # Rewrite only on change, so an unchanged unit keeps its time stamp.
  set(old "")
  if(EXISTS "${out}")
    file(READ "${out}" old)
  endif()
  if(NOT old STREQUAL text)
    file(WRITE "${out}" "${text}")
  endif()
endfunction()

if(CMAKE_SCRIPT_MODE_FILE STREQUAL CMAKE_CURRENT_LIST_FILE)
  foreach(v OUT BINDIR SYSCONFDIR DOCDIR)
    if(NOT DEFINED ${v})
      message(FATAL_ERROR "flockd_unit.cmake: -D${v}= is required")
    endif()
  endforeach()
  flockd_render_unit("${OUT}" "${BINDIR}" "${SYSCONFDIR}" "${DOCDIR}")
endif()
