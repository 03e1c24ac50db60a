# rig::sim_acoustics: the generative IQ model (docs/physics.md §2) and offline recording scenarios.
rig_add_library(sim_acoustics
  SOURCES src/air.cpp src/surface.cpp src/envelope.cpp src/kinematics.cpp src/medium.cpp
          src/scatter_field.cpp src/diffuse.cpp src/iq_model.cpp src/motion_profiles.cpp src/scenario.cpp
  DEPS rig::protocols nlohmann_json::nlohmann_json)
# The model never reads errno; without it GCC can inline sqrt and vectorise the hot loops.
target_compile_options(rig_sim_acoustics PRIVATE -fno-math-errno)
# Under ThreadSanitizer the model is not instrumented: it is pure computation on the IQ worker's
# own buffers (the hand-offs between threads are in rig::sim_devices, which is instrumented), and
# instrumented it runs too slowly for rig-sim to keep real time, so points would come out invalid.
if(RIG_SANITIZE STREQUAL "thread")
  target_compile_options(rig_sim_acoustics PRIVATE -fno-sanitize=thread)
endif()
