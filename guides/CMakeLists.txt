# guides/: passive virtual guides as virtual mechanisms (axis, plane, point_at,
# path, cone) between the operator's targets and the controller's control points
hc_add_module(guides SOURCES src/guide_config.cpp DEPS hc::rt hc::sim hc::control)
target_sources(hc_guides PRIVATE src/guide_model.cpp src/mechanism.cpp src/guide_step.cpp)
