# rig::analysis: velocity estimator (docs/physics.md §3), scoring against ground truth (§4) and the
# analysis of one recorded sweep point (clock fits, truth from mocap, every method scored).
rig_add_library(analysis
  SOURCES src/velocity_formulas.cpp src/estimator.cpp src/filter.cpp src/series.cpp src/scoring.cpp src/pipeline.cpp
          src/point_analysis.cpp src/recording_context.cpp
  DEPS rig::protocols rig::devices rig::sweep rig::timesync)
