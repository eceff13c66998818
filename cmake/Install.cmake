# Installation, the CMake package and the Debian package.
#
# `cmake --install build [--prefix P]` puts
#   bin/lidar-denoise
#   share/lidar-denoise/{models,config,pcaps}   the shipped models, configurations (paths in
#                                               them stay relative: ../models/...) and captures
#   etc/lidar-denoise/*.yaml                    the same configurations with absolute paths, for
#                                               the service (sysconfdir: /etc for prefix /usr)
#   lib/systemd/system/lidar-denoise@.service   `systemctl start lidar-denoise@vlp16`
#   include/, lib/, lib/cmake/lidar_denoise/    find_package(lidar_denoise): the range image,
#                                               the drivers and the engine as ldn:: targets
# `cpack -G DEB` (in build/) makes the Debian package of the same tree.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(LDN_DATADIR "${CMAKE_INSTALL_DATADIR}/lidar-denoise")

# --- Libraries for embedding: core (range image, engine, classical filters) and drivers ----
set(LDN_EXPORTED_LIBRARIES
  ldn_core ldn_nn ldn_filters ldn_drivers_common ldn_io ldn_velodyne ldn_ouster ldn_drivers)
foreach(lib IN LISTS LDN_EXPORTED_LIBRARIES)
  # Public headers live in <module>/include/ldn/...; installed, they all go to include/ldn/.
  get_target_property(dirs ${lib} INTERFACE_INCLUDE_DIRECTORIES)
  string(REPLACE "ldn_" "" short ${lib})
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${short})
  if(NOT dirs)
    continue()  # headers come with the libraries it links
  endif()
  set(interface_dirs "")
  foreach(dir IN LISTS dirs)
    list(APPEND interface_dirs "$<BUILD_INTERFACE:${dir}>")
    install(DIRECTORY "${dir}/ldn" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
  endforeach()
  list(APPEND interface_dirs "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
  set_target_properties(${lib} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${interface_dirs}")
endforeach()
install(TARGETS ${LDN_EXPORTED_LIBRARIES} EXPORT lidar_denoise_targets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
install(EXPORT lidar_denoise_targets NAMESPACE ldn::
  FILE lidar_denoiseTargets.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lidar_denoise COMPONENT dev)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/lidar_denoiseConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/lidar_denoiseConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lidar_denoise)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/lidar_denoiseConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/lidar_denoiseConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/lidar_denoiseConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lidar_denoise COMPONENT dev)

# --- The program and what it reads -------------------------------------------------------
install(TARGETS lidar-denoise RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${LDN_DATADIR}/models COMPONENT runtime
  FILES_MATCHING PATTERN "*.safetensors" PATTERN "*.md" PATTERN "*.args")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/ DESTINATION ${LDN_DATADIR}/config COMPONENT runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/pcaps/ DESTINATION ${LDN_DATADIR}/pcaps COMPONENT runtime)

# Service configurations: the shipped ones with every relative path made absolute, because
# /etc/lidar-denoise/ is not beside models/ (see packaging/absolute_config_paths.cmake).
file(GLOB LDN_SHIPPED_CONFIGS ${PROJECT_SOURCE_DIR}/config/*.yaml)
set(LDN_SERVICE_CONFIG_DIR ${CMAKE_CURRENT_BINARY_DIR}/service-config)
# The prefix is the install-time one: `--prefix STAGE` and CPack's /usr both come out right.
install(CODE "
  set(LDN_CONFIGS \"${LDN_SHIPPED_CONFIGS}\")
  set(LDN_FINAL_CONFIG_DIR \"\${CMAKE_INSTALL_PREFIX}/${LDN_DATADIR}/config\")
  set(LDN_OUT_DIR \"${LDN_SERVICE_CONFIG_DIR}\")
  include(\"${PROJECT_SOURCE_DIR}/packaging/absolute_config_paths.cmake\")
" COMPONENT runtime)
install(DIRECTORY ${LDN_SERVICE_CONFIG_DIR}/ DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/lidar-denoise
  COMPONENT runtime)
configure_file(${PROJECT_SOURCE_DIR}/packaging/lidar-denoise@.service.in
  ${CMAKE_CURRENT_BINARY_DIR}/lidar-denoise@.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/lidar-denoise@.service
  DESTINATION lib/systemd/system COMPONENT runtime)

# --- Debian package ------------------------------------------------------------------------
set(CPACK_PACKAGE_NAME lidar-denoise)
set(CPACK_PACKAGE_VENDOR "lidar-denoise")
set(CPACK_PACKAGE_CONTACT "lidar-denoise maintainers <maintainers@lidar-denoise.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Real-time LiDAR snow filter (4DenoiseNet) publishing ROS 2 PointCloud2 over Cyclone DDS")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
# The package installs where the build was configured to (configure with
# -DCMAKE_INSTALL_PREFIX=/usr for a distribution package: configurations then go to /etc), so
# the paths compiled into the service unit and the configurations hold in the package too.
set(CPACK_PACKAGING_INSTALL_PREFIX ${CMAKE_INSTALL_PREFIX})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The service's configurations are conffiles: an upgrade keeps a user's edits.
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_BINARY_DIR}/conffiles)
set(LDN_CONFFILES "")
foreach(cfg IN LISTS LDN_SHIPPED_CONFIGS)
  get_filename_component(name ${cfg} NAME)
  string(APPEND LDN_CONFFILES "${CMAKE_INSTALL_FULL_SYSCONFDIR}/lidar-denoise/${name}\n")
endforeach()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/conffiles "${LDN_CONFFILES}")
include(CPack)
