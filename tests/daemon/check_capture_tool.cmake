# Runs flockd-capture on a sample capture: decoded lines and exit 0; then on a file with a
# line that is not a record: exit 65 and the line named.
execute_process(COMMAND ${TOOL} ${INPUT} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "flockd-capture exited ${rc}: ${err}")
endif()
foreach(expected "setpoint position" "safelink" "E7E7E7E701")
  string(FIND "${out}" "${expected}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "no '${expected}' in the output:\n${out}")
  endif()
endforeach()

file(READ ${INPUT} good)
set(bad_file "${CMAKE_CURRENT_BINARY_DIR}/capture-bad.jsonl")
file(WRITE ${bad_file} "${good}{\"t\": \"soon\"}\n")
execute_process(COMMAND ${TOOL} ${bad_file} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(NOT rc EQUAL 65)
  message(FATAL_ERROR "a bad line should exit 65, got ${rc}")
endif()
string(FIND "${out}" "line " at)
if(at EQUAL -1)
  message(FATAL_ERROR "the bad line is not named:\n${out}")
endif()
