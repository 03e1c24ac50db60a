// rig::core is header-only today; this translation unit gives the target a home for the
// config and logging helpers that rigd adds.
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
