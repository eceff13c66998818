# What the product publishes and records, read by the libraries ROS 2 / Foxglove users run
# (npm packages pinned in package.json / package-lock.json, installed by `npm ci` here).
# Skipped (exit 77) when node or node_modules is missing.
foreach(check IN ITEMS wire mcap)
  if(check STREQUAL wire)
    set(name Interop.WirePayloadsDecodeWithFoxgloveRos2Deserializer)
  else()
    set(name Interop.McapRecordingsOpenInMcapCoreAndSurviveAKill)
  endif()
  add_test(NAME ${name}
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/${check}_interop.sh $<TARGET_FILE:lidar-denoise>
            ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/${check})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS interop)
endforeach()
