# Install layout and the Debian package (cpack -G DEB). Debian 12 paths: binaries in /usr/bin and
# /usr/sbin, the unit in /lib/systemd/system, the configuration in /etc/picker as a conffile.
include(GNUInstallDirs)

install(TARGETS pickerd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(TARGETS picker picker-robot-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The installed station.yaml is the shipped simulated cell with installed paths: models from
# /usr/share/picker, scans in the service's state folder, Modbus on port 502 on every interface, the
# web view on this machine only until web.bind_address opens it, the web token postinst creates.
file(READ ${PROJECT_SOURCE_DIR}/firmware_cfg/station.yaml PICKER_STATION_YAML)
foreach(pair "mesh: models/|mesh: /usr/share/picker/models/"
             "scan_folder: /var/tmp/picker/scans|scan_folder: /var/lib/picker/scans"
             "backend: modbus-tcp\n  bind_address: 127.0.0.1|backend: modbus-tcp\n  bind_address: 0.0.0.0"
             "port: 1502|port: 502"
             "token_file: /var/tmp/picker/web-token|token_file: /var/lib/picker/web-token"
             "PLC on Modbus TCP 127.0.0.1:1502|PLC on Modbus TCP port 502")
  string(REPLACE "|" ";" pair "${pair}")
  list(GET pair 0 from)
  list(GET pair 1 to)
  string(FIND "${PICKER_STATION_YAML}" "${from}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "packaging: '${from}' not found in firmware_cfg/station.yaml")
  endif()
  string(REPLACE "${from}" "${to}" PICKER_STATION_YAML "${PICKER_STATION_YAML}")
endforeach()
file(WRITE ${PROJECT_BINARY_DIR}/installed/station.yaml "${PICKER_STATION_YAML}")
set_property(DIRECTORY ${PROJECT_SOURCE_DIR} APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/firmware_cfg/station.yaml)
install(FILES ${PROJECT_BINARY_DIR}/installed/station.yaml DESTINATION /etc/picker PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
# The conveyor station's vision file and its pixel-to-belt calibration, beside station.yaml, the
# detector's model from /usr/share/picker.
file(READ ${PROJECT_SOURCE_DIR}/firmware_cfg/conveyor.yaml PICKER_CONVEYOR_YAML)
string(FIND "${PICKER_CONVEYOR_YAML}" "model: models/" at)
if(at EQUAL -1)
  message(FATAL_ERROR "packaging: 'model: models/' not found in firmware_cfg/conveyor.yaml")
endif()
string(REPLACE "model: models/" "model: /usr/share/picker/models/" PICKER_CONVEYOR_YAML "${PICKER_CONVEYOR_YAML}")
file(WRITE ${PROJECT_BINARY_DIR}/installed/conveyor.yaml "${PICKER_CONVEYOR_YAML}")
set_property(DIRECTORY ${PROJECT_SOURCE_DIR} APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/firmware_cfg/conveyor.yaml)
install(FILES ${PROJECT_BINARY_DIR}/installed/conveyor.yaml ${PROJECT_SOURCE_DIR}/firmware_cfg/conveyor-calibration.yaml
        DESTINATION /etc/picker PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/firmware_cfg/models DESTINATION ${CMAKE_INSTALL_DATADIR}/picker
        FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(FILES ${PROJECT_SOURCE_DIR}/services/pickerd.service DESTINATION /lib/systemd/system
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)

# Documentation: the generated references, the Debian copyright and changelog (gzip -9n).
set(PICKER_DOC_DIR ${CMAKE_INSTALL_DATADIR}/doc/picker)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/docs/plc-interface.md
              ${PROJECT_SOURCE_DIR}/docs/packml.md ${PROJECT_SOURCE_DIR}/docs/faults.md ${PROJECT_SOURCE_DIR}/docs/configuration.md
              ${PROJECT_SOURCE_DIR}/docs/packaging.md ${PROJECT_SOURCE_DIR}/docs/calibration.md
              ${PROJECT_SOURCE_DIR}/docs/robot-link.md ${PROJECT_SOURCE_DIR}/docs/devices.md
              ${PROJECT_SOURCE_DIR}/docs/web.md ${PROJECT_SOURCE_DIR}/docs/web-api.md ${PROJECT_SOURCE_DIR}/docs/web-station.png
              ${PROJECT_SOURCE_DIR}/docs/conveyor.md
              ${CMAKE_CURRENT_SOURCE_DIR}/debian/copyright
        DESTINATION ${PICKER_DOC_DIR} PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)

find_program(GZIP gzip REQUIRED)
find_program(HELP2MAN help2man REQUIRED)
set(PICKER_PKG_DIR ${PROJECT_BINARY_DIR}/pkg)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/debian/changelog.in ${PICKER_PKG_DIR}/changelog @ONLY)
add_custom_command(OUTPUT ${PICKER_PKG_DIR}/changelog.Debian.gz
  COMMAND ${GZIP} -9nc ${PICKER_PKG_DIR}/changelog > ${PICKER_PKG_DIR}/changelog.Debian.gz
  DEPENDS ${PICKER_PKG_DIR}/changelog VERBATIM)
# Man pages from each program's --help and --version.
add_custom_command(OUTPUT ${PICKER_PKG_DIR}/pickerd.8.gz
  COMMAND ${HELP2MAN} --no-info --section=8 --name "vision-guided bin-picking station daemon"
          --include ${CMAKE_CURRENT_SOURCE_DIR}/man/pickerd.h2m -o ${PICKER_PKG_DIR}/pickerd.8 $<TARGET_FILE:pickerd>
  COMMAND ${GZIP} -9nf ${PICKER_PKG_DIR}/pickerd.8
  DEPENDS pickerd ${CMAKE_CURRENT_SOURCE_DIR}/man/pickerd.h2m VERBATIM)
add_custom_command(OUTPUT ${PICKER_PKG_DIR}/picker.1.gz
  COMMAND ${HELP2MAN} --no-info --section=1 --name "bin-picking station tool: perceive, simulate, PLC, docs"
          --include ${CMAKE_CURRENT_SOURCE_DIR}/man/picker.h2m -o ${PICKER_PKG_DIR}/picker.1 $<TARGET_FILE:picker>
  COMMAND ${GZIP} -9nf ${PICKER_PKG_DIR}/picker.1
  DEPENDS picker ${CMAKE_CURRENT_SOURCE_DIR}/man/picker.h2m VERBATIM)
add_custom_command(OUTPUT ${PICKER_PKG_DIR}/picker-robot-sim.1.gz
  COMMAND ${HELP2MAN} --no-info --section=1 --name "simulated robot serving the station's DDS robot link"
          --include ${CMAKE_CURRENT_SOURCE_DIR}/man/picker-robot-sim.h2m -o ${PICKER_PKG_DIR}/picker-robot-sim.1
          $<TARGET_FILE:picker-robot-sim>
  COMMAND ${GZIP} -9nf ${PICKER_PKG_DIR}/picker-robot-sim.1
  DEPENDS picker-robot-sim ${CMAKE_CURRENT_SOURCE_DIR}/man/picker-robot-sim.h2m VERBATIM)
add_custom_target(picker_package_files ALL DEPENDS ${PICKER_PKG_DIR}/changelog.Debian.gz
                  ${PICKER_PKG_DIR}/pickerd.8.gz ${PICKER_PKG_DIR}/picker.1.gz ${PICKER_PKG_DIR}/picker-robot-sim.1.gz)
install(FILES ${PICKER_PKG_DIR}/changelog.Debian.gz DESTINATION ${PICKER_DOC_DIR}
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(FILES ${PICKER_PKG_DIR}/pickerd.8.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man8
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(FILES ${PICKER_PKG_DIR}/picker.1.gz ${PICKER_PKG_DIR}/picker-robot-sim.1.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/debian/lintian-overrides DESTINATION ${CMAKE_INSTALL_DATADIR}/lintian/overrides
        RENAME picker PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)

# The package. Depends come from dpkg-shlibdeps on the installed binaries, plus what the
# maintainer scripts call.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME picker)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "picker maintainers <maintainers@users.noreply.picker.example>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "vision-guided bin-picking station")
# CPack puts the summary on the Description line and indents these lines itself.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "picker runs a bin-picking cell as a black-box station for a PLC: Modbus
TCP and digital I/O in, status registers out. A PackML supervisor drives
depth-camera capture, 3D perception (plane removal, clustering, PCA and ICP
registration) and robot motion. Devices: OpenNI2 depth cameras and recorded
frames, a robot over Cyclone DDS (ROS 2 compatible topics), CANopen grippers
over SocketCAN and pneumatic grippers on digital I/O. A second station kind
sorts screwdriver bits off a moving conveyor with a 2D camera (V4L2,
GStreamer, video or image replay), a YOLO-family detector run by OpenCV DNN
and an encoder-driven tracker. Every device has a simulated backend, so a
cell can be commissioned before the hardware arrives.")
# GStreamer camera pipelines: videoconvert and appsink (base), v4l2src (good).
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "gstreamer1.0-plugins-base, gstreamer1.0-plugins-good")
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://picker.invalid/")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, init-system-helpers (>= 1.52)")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS OFF)
set(CPACK_STRIP_FILES ON)
set(CPACK_SET_DESTDIR OFF)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/conffiles ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm ${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm)
include(CPack)
