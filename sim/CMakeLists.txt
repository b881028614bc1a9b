find_package(Eigen3 3.3 REQUIRED NO_MODULE)
hc_add_module(sim
  SOURCES src/lie.cpp src/model.cpp src/kinematics.cpp src/dynamics.cpp src/integrator.cpp
  DEPS hc::rt Eigen3::Eigen)
