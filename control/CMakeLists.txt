hc_add_module(control
  SOURCES src/control_point.cpp src/controller_names.cpp src/controller_setup.cpp src/inputs.cpp
          src/velocity.cpp src/internal_task.cpp src/constraint_solve.cpp src/energy_booking.cpp
          src/controller_step.cpp src/passivity.cpp src/infeasibility.cpp src/constraints.cpp
          src/contact_rows.cpp
  DEPS hc::rt hc::sim hc::contact)
target_sources(hc_control PRIVATE src/trajectory.cpp src/joint_values.cpp)  # issue 10: trajectories, named joint values
target_sources(hc_control PRIVATE src/device_port.cpp)  # issue 13: the device port's observer and passivity controller
