# Installing batrig (GNUInstallDirs) and packaging it as a .deb (CPack): scripts/package.
#   bin/                         rigd, rigctl, rig-sim, rig-estimate
#   share/batrig/web/            the page, with uPlot vendored under vendor/uplot/ (not node_modules)
#   share/batrig/openapi.json
#   share/batrig/examples/       bench, simulator, sweep, scenario and surface files (the simulated
#                                rig runs from here; not under doc/, which systems may omit)
#   share/doc/batrig/            README, docs/
# rigd finds share/batrig relative to its own executable (rigd --data-dir overrides).
include(GNUInstallDirs)

install(TARGETS rigd rigctl rig-sim rig-estimate RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
set(RIG_DATA ${CMAKE_INSTALL_DATADIR}/batrig)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/public/ DESTINATION ${RIG_DATA}/web)
# uPlot comes from web/node_modules (npm ci in scripts/setup, from the lock file): the two files
# the page loads are copied into the install, so nothing at run time reads node_modules.
install(FILES ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.iife.min.js
              ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.min.css
              ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/LICENSE
        DESTINATION ${RIG_DATA}/web/vendor/uplot)
install(FILES ${PROJECT_SOURCE_DIR}/protocols/openapi.json DESTINATION ${RIG_DATA})
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ ${PROJECT_SOURCE_DIR}/protocols/docs/
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs)
install(FILES ${PROJECT_SOURCE_DIR}/fixtures/bench-example.json ${PROJECT_SOURCE_DIR}/fixtures/bench-sim.json
              ${PROJECT_SOURCE_DIR}/fixtures/sim.json
        DESTINATION ${RIG_DATA}/examples)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/fixtures/sweeps ${PROJECT_SOURCE_DIR}/fixtures/scenarios
                  ${PROJECT_SOURCE_DIR}/fixtures/surfaces
        DESTINATION ${RIG_DATA}/examples)

# The .deb: runtime libraries from Debian 12's packages; a batrig system user in dialout, and
# /etc/batrig and /var/lib/batrig, made by postinst.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME batrig)
set(CPACK_PACKAGE_VENDOR "batrig")
set(CPACK_PACKAGE_CONTACT "batrig maintainers <batrig@example.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1, libserialport0, libsqlite3-0, adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_SOURCE_DIR}/postinst)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_STRIP_FILES ON)
include(CPack)
