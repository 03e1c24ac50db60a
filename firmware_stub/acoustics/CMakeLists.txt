# rig::sim_acoustics: the generative IQ model (docs/physics.md §2) and offline recording scenarios.
rig_add_library(sim_acoustics
  SOURCES src/air.cpp src/surface.cpp src/envelope.cpp src/kinematics.cpp src/medium.cpp
          src/scatter_field.cpp src/diffuse.cpp src/iq_model.cpp src/motion_profiles.cpp src/scenario.cpp
  DEPS rig::protocols nlohmann_json::nlohmann_json)
# The model never reads errno; without it GCC can inline sqrt and vectorise the hot loops.
target_compile_options(rig_sim_acoustics PRIVATE -fno-math-errno)
