hc_add_module(control
  SOURCES src/control_point.cpp src/controller.cpp src/passivity.cpp src/infeasibility.cpp src/constraints.cpp
  DEPS hc::rt hc::sim hc::contact)
