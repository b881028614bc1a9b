# guides/: passive virtual guides as virtual mechanisms (axis, plane, point_at,
# path, cone) between the operator's targets and the controller's control points
hc_add_module(guides SOURCES src/guide_config.cpp DEPS hc::rt hc::sim hc::control)
