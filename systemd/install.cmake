# Install-time part of systemd/CMakeLists.txt (install(SCRIPT)): the unit's paths follow
# the prefix given to `cmake --install --prefix` (or configured), and an existing
# /etc/flockd/flockd.yaml is never overwritten. Set before this runs (install(CODE)):
# FLOCKD_SYSTEMD_DIR, FLOCKD_INSTALL_BINDIR, FLOCKD_INSTALL_SYSCONFDIR, FLOCKD_INSTALL_DOCDIR.

include("${FLOCKD_SYSTEMD_DIR}/flockd_unit.cmake")

string(REGEX REPLACE "(.)/+$" "\\1" _flockd_prefix "${CMAKE_INSTALL_PREFIX}")

# Relative dirs resolve against the prefix, and sysconfdir as GNUInstallDirs does it:
# prefix / or /usr -> /etc, /opt/<pkg> -> /etc/opt/<pkg>, else <prefix>/etc.
foreach(_flockd_dir BINDIR SYSCONFDIR DOCDIR)
  set(_flockd_rel "${FLOCKD_INSTALL_${_flockd_dir}}")
  if(IS_ABSOLUTE "${_flockd_rel}")
    set(_flockd_${_flockd_dir} "${_flockd_rel}")
  elseif(_flockd_dir STREQUAL "SYSCONFDIR" AND _flockd_prefix MATCHES "^/(usr)?$")
    set(_flockd_${_flockd_dir} "/${_flockd_rel}")
  elseif(_flockd_dir STREQUAL "SYSCONFDIR" AND _flockd_prefix MATCHES "^/opt/")
    set(_flockd_${_flockd_dir} "/${_flockd_rel}${_flockd_prefix}")
  elseif(_flockd_prefix STREQUAL "/")
    set(_flockd_${_flockd_dir} "/${_flockd_rel}")
  else()
    set(_flockd_${_flockd_dir} "${_flockd_prefix}/${_flockd_rel}")
  endif()
endforeach()

# The unit: <prefix>/lib/systemd/system/flockd.service.
set(_flockd_unit "$ENV{DESTDIR}${_flockd_prefix}/lib/systemd/system/flockd.service")
string(REPLACE "//" "/" _flockd_unit "${_flockd_unit}")
message(STATUS "Installing: ${_flockd_unit}")
get_filename_component(_flockd_unit_dir "${_flockd_unit}" DIRECTORY)
file(MAKE_DIRECTORY "${_flockd_unit_dir}")
flockd_render_unit("${_flockd_unit}" "${_flockd_BINDIR}" "${_flockd_SYSCONFDIR}" "${_flockd_DOCDIR}")
list(APPEND CMAKE_INSTALL_MANIFEST_FILES "${_flockd_unit}")

# The config: <sysconfdir>/flockd/flockd.yaml, only if there is none (operators edit it).
# file(INSTALL) prepends DESTDIR itself; the existence check must do it by hand.
set(_flockd_conf_dir "${_flockd_SYSCONFDIR}/flockd")
if(EXISTS "$ENV{DESTDIR}${_flockd_conf_dir}/flockd.yaml")
  message(STATUS "Keeping: $ENV{DESTDIR}${_flockd_conf_dir}/flockd.yaml (the shipped one is "
                 "${_flockd_DOCDIR}/flockd.yaml)")
else()
  file(INSTALL "${FLOCKD_SYSTEMD_DIR}/flockd.yaml" DESTINATION "${_flockd_conf_dir}"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
endif()
