# rig::analysis: velocity estimator (physics.md §3) and scoring against ground truth (§4).
rig_add_library(analysis
  SOURCES src/velocity_formulas.cpp src/estimator.cpp src/filter.cpp src/series.cpp src/scoring.cpp src/pipeline.cpp
  DEPS rig::protocols)
