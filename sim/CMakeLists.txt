find_package(Eigen3 3.3 REQUIRED NO_MODULE)
hc_add_module(sim
  SOURCES src/lie.cpp src/model.cpp
  DEPS hc::rt Eigen3::Eigen)
