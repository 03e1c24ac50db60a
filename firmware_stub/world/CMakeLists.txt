# rig::sim_world: the simulator's world model (stand trajectory, drone on the stand, surfaces,
# air, device clocks).
rig_add_library(sim_world SOURCES src/trajectory.cpp src/world.cpp DEPS rig::sim_acoustics)
