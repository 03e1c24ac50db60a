# rig::protocols: sans-I/O wire codecs shared by rigd and the simulator. Standard library only.
rig_add_library(protocols SOURCES src/redswallow.cpp src/evalkit.cpp src/grbl.cpp src/grbl_settings.cpp src/natnet.cpp src/crtp.cpp src/crazyradio.cpp)
