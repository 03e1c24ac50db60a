# Installing batrig (GNUInstallDirs) and packaging it as a .deb (CPack): scripts/package.
#   bin/                         rigd, rigctl, rig-sim, rig-estimate
#   share/batrig/web/            the page, with uPlot vendored under vendor/uplot/ (not node_modules)
#   share/batrig/openapi.json
#   share/batrig/examples/       bench, simulator, sweep, scenario and surface files (the simulated
#                                rig runs from here; not under doc/, which systems may omit)
#   share/doc/batrig/            README, docs/ (service.md: running rigd as a service)
#   share/man/man1/              rigd.1, rigctl.1
#   share/bash-completion/completions/rigctl
#   lib/systemd/system/rigd.service   the service on a real bench (enabled by hand, never by postinst)
#   lib/udev/rules.d/60-batrig.rules  /dev/batrig/{evalkit,stand}, access to the Crazyradio
# Relative to the prefix, so the .deb (prefix /usr) puts the unit and rules in /usr/lib/..., which
# systemd and udev read on Debian 12 (merged /usr: /lib is /usr/lib).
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
install(FILES ${PROJECT_SOURCE_DIR}/protocols/openapi.json ${PROJECT_SOURCE_DIR}/protocols/junit.xsd DESTINATION ${RIG_DATA})
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ ${PROJECT_SOURCE_DIR}/protocols/docs/
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs
        PATTERN man EXCLUDE)  # docs/man/ goes to the man directory below
install(FILES ${PROJECT_SOURCE_DIR}/fixtures/bench-example.json ${PROJECT_SOURCE_DIR}/fixtures/bench-sim.json
              ${PROJECT_SOURCE_DIR}/fixtures/sim.json
        DESTINATION ${RIG_DATA}/examples)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/fixtures/sweeps ${PROJECT_SOURCE_DIR}/fixtures/jobs ${PROJECT_SOURCE_DIR}/fixtures/scenarios
                  ${PROJECT_SOURCE_DIR}/fixtures/surfaces
        DESTINATION ${RIG_DATA}/examples)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/rigd.1 ${PROJECT_SOURCE_DIR}/docs/man/rigctl.1
        DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES rigctl.bash-completion DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME rigctl)
install(FILES rigd.service DESTINATION lib/systemd/system)
install(FILES 60-batrig.rules DESTINATION lib/udev/rules.d)

# The .deb: runtime libraries from Debian 12's packages (libsystemd0: sd_notify and the journal;
# libssl3: rigd's HTTPS; libcurl4: rigctl's client and webhooks; libspdlog1.10 and libfmt9: the
# logs; libdate-tz3 with tzdata: job schedules in local time). test_install.sh holds every
# library the programs load against this list. postinst makes the batrig system user (in
# dialout), /etc/batrig with the bench, an API token and a self-signed certificate, and
# /var/lib/batrig; prerm stops the service on removal.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME batrig)
set(CPACK_PACKAGE_VENDOR "batrig")
set(CPACK_PACKAGE_CONTACT "batrig maintainers <batrig@example.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1, libserialport0, libusb-1.0-0, libsqlite3-0, libsystemd0, libssl3, libcurl4, libspdlog1.10, libfmt9, libdate-tz3, tzdata, openssl, adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_SOURCE_DIR}/postinst ${CMAKE_CURRENT_SOURCE_DIR}/prerm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_STRIP_FILES ON)
include(CPack)
