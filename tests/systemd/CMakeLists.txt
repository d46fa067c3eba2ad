# The systemd integration (systemd/): the unit under systemd-analyze, the installed tree.
# Bash scripts; each works in its own temp dir and removes it. Exit 77 = skipped (no
# systemd-analyze on the machine).

set(_systemd_tests ${CMAKE_CURRENT_SOURCE_DIR})
set(_renderer ${PROJECT_SOURCE_DIR}/systemd/flockd_unit.cmake)

foreach(mode verify typos security)
  if(mode STREQUAL "verify")
    set(name systemd_analyze_verify)
  else()
    set(name systemd_analyze_${mode})
  endif()
  add_test(NAME ${name}
           COMMAND bash ${_systemd_tests}/verify_unit.sh ${mode} ${CMAKE_COMMAND} ${_renderer}
                   $<TARGET_FILE:flockd>)
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 30)
endforeach()

# Installs the whole build into temp dirs: needs flockd, flockctl and flockd-capture built.
add_test(NAME systemd_install_tree
         COMMAND bash ${_systemd_tests}/install_tree.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR})
set_tests_properties(systemd_install_tree PROPERTIES TIMEOUT 60)
