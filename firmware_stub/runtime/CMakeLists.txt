# Simulator endpoints: pseudo-terminals (and, with the Crazyflie and NatNet devices, UDP).
rig_add_library(sim_runtime SOURCES src/pty_endpoint.cpp DEPS Boost::headers)
