# The openapi_lint test (tests/server/CMakeLists.txt): writes the document tilf serve answers at
# /v1/openapi.json (`tilf api openapi`) to a file and lints it with the pinned redocly
# (deploy/tools, installed by deploy/setup.sh) under its recommended rules; any error or
# warning fails. cmake -D TILF=… -D REDOCLY=… -D CONFIG=… -D OUT=… -P openapi_lint.cmake
if(NOT EXISTS "${REDOCLY}")
  message(FATAL_ERROR "openapi_lint: ${REDOCLY} is missing; run deploy/setup.sh")
endif()
execute_process(COMMAND "${TILF}" api openapi OUTPUT_FILE "${OUT}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "openapi_lint: `tilf api openapi` failed (${rc})")
endif()
# redocly's only network uses, telemetry and the new-version notice, are switched off.
set(ENV{REDOCLY_TELEMETRY} off)
set(ENV{REDOCLY_SUPPRESS_UPDATE_NOTICE} true)
execute_process(COMMAND "${REDOCLY}" lint --config "${CONFIG}" --format json "${OUT}"
                OUTPUT_VARIABLE report ERROR_VARIABLE log RESULT_VARIABLE rc)
string(JSON errors ERROR_VARIABLE json_error GET "${report}" totals errors)
string(JSON warnings ERROR_VARIABLE json_error GET "${report}" totals warnings)
if(json_error)
  message(FATAL_ERROR "openapi_lint: redocly gave no report (exit ${rc}): ${log}")
endif()
if(NOT errors EQUAL 0 OR NOT warnings EQUAL 0 OR NOT rc EQUAL 0)
  # Readable form of the same problems.
  execute_process(COMMAND "${REDOCLY}" lint --config "${CONFIG}" "${OUT}")
  message(FATAL_ERROR "openapi_lint: ${errors} errors, ${warnings} warnings (redocly exit ${rc})")
endif()
message(STATUS "openapi_lint: ${OUT}: no errors, no warnings")
