# Install-time step (cmake/Install.cmake): writes a copy of every shipped configuration whose
# relative paths (models, calibrations, Cyclone XMLs: relative to the file's own folder) point
# into the installed share/lidar-denoise/config/ instead, for /etc/lidar-denoise/.
# In: LDN_CONFIGS (source files), LDN_FINAL_CONFIG_DIR (where share/.../config ends up on the
# target system), LDN_OUT_DIR.
file(MAKE_DIRECTORY "${LDN_OUT_DIR}")
foreach(cfg IN LISTS LDN_CONFIGS)
  get_filename_component(name "${cfg}" NAME)
  file(READ "${cfg}" text)
  # Values that are relative file paths: `key: some/path.ext` where the value has a slash or a
  # known extension and does not start with / or a URI scheme.
  string(REGEX REPLACE "(model|calibration|metadata|cyclone_config): +([.A-Za-z0-9_][^ \n#:]*\\.(safetensors|yaml|xml|json))"
         "\\1: ${LDN_FINAL_CONFIG_DIR}/\\2" text "${text}")
  file(WRITE "${LDN_OUT_DIR}/${name}" "${text}")
endforeach()
