#pragma once
// A run as a JUnit XML report, for a CI server (Jenkins, GitLab) reading a nightly job's result:
// one <testsuite> per surface and height (its run, sweep, bench, surface and height as
// <properties>), one <testcase> per point × method with the method's metrics as name=value lines
// in its <system-out> (the schema CI servers validate, protocols/junit.xsd, allows no properties
// in a testcase); a method graded below pass is a <failure> (its verdict and the
// sweep's limits in the message), a point that failed on a device fault an <error> (the reason),
// an invalid or skipped point <skipped> (the reason). Times in seconds from the points' stored
// start and end; a point's time is shared between its method cases, so the suites sum right.
// Pure: the run's JSON (get_run) in, XML text out.

#include <string>

#include <nlohmann/json.hpp>

namespace rig::api {

std::string junit_report(const nlohmann::json& run);

}  // namespace rig::api
