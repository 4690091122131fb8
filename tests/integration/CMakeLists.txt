set(PICKER_IT_ENV "PICKER_SOURCE_DIR=${PROJECT_SOURCE_DIR}" "PICKER_BUILD_DIR=${PROJECT_BINARY_DIR}"
                   "PICKER_DATA_DIR=${PICKER_DATA_DIR}")
add_test(NAME integration.config_errors COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/config_errors_test.sh)
add_test(NAME integration.docs_current COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/docs_current_test.sh)
add_test(NAME integration.mbpoll COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mbpoll_test.sh)
add_test(NAME integration.pymodbus COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_test.py)
set_tests_properties(integration.config_errors integration.docs_current integration.mbpoll integration.pymodbus
                     PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300)
# Both start pickerd, each on its own port; serialised to keep the two cores for the station.
set_tests_properties(integration.mbpoll integration.pymodbus PROPERTIES RESOURCE_LOCK pickerd)
# Installs the .deb on this host with apt (root); skipped with the reason elsewhere.
add_test(NAME integration.package COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh)
set_tests_properties(integration.package PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 600
                     SKIP_RETURN_CODE 77 RESOURCE_LOCK pickerd)
add_test(NAME integration.real_backends COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/real_backends_test.py)
set_tests_properties(integration.real_backends PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300
                     RESOURCE_LOCK pickerd)
# pickerd with exceptions injected in the capture, a robot move and the Modbus server.
add_test(NAME integration.exceptions COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/exceptions_test.py)
set_tests_properties(integration.exceptions PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300
                     RESOURCE_LOCK pickerd)
add_test(NAME integration.calib COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calib_test.sh)
set_tests_properties(integration.calib PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300)
# Every reference recording is the one its MANIFEST names, byte for byte, and nothing else is there.
add_test(NAME integration.data_manifest COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/data_manifest_test.sh)
set_tests_properties(integration.data_manifest PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}")
add_test(NAME integration.perceive_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/perceive_cli_test.sh)
set_tests_properties(integration.perceive_cli PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300)
add_test(NAME integration.cli_help COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_help_test.sh)
set_tests_properties(integration.cli_help PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}")
add_test(NAME integration.reload COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reload_test.sh)
set_tests_properties(integration.reload PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 120 RESOURCE_LOCK pickerd)
# The web view in headless chromium while the demo runs, and its commands against the station.
add_test(NAME integration.web_browser COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web_browser_test.py)
set_tests_properties(integration.web_browser PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300 RESOURCE_LOCK pickerd)
add_test(NAME integration.sim_conveyor COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim_conveyor_test.sh)
set_tests_properties(integration.sim_conveyor PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 120)
add_test(NAME integration.detect_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/detect_cli_test.sh)
set_tests_properties(integration.detect_cli PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 120)
add_test(NAME integration.train_scripts COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/train_scripts_test.sh)
set_tests_properties(integration.train_scripts PROPERTIES ENVIRONMENT "${PICKER_IT_ENV}" TIMEOUT 300)
