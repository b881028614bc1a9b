# contact/: the bounded LCP solvers, and collision detection (shapes, libccd
# narrow phase, broad phase, manifolds, CollisionWorld)
set(HC_CONTACT_SOURCES src/lcp.cpp)
if(HC_WITH_LIBCCD)
  find_package(ccd REQUIRED)
  list(APPEND HC_CONTACT_SOURCES src/shapes.cpp src/narrow_phase.cpp src/closed_forms.cpp
       src/manifold.cpp src/collision_world.cpp)
endif()
hc_add_module(contact SOURCES ${HC_CONTACT_SOURCES} DEPS hc::rt hc::sim)
if(HC_WITH_LIBCCD)
  target_link_libraries(hc_contact PRIVATE ccd)
  target_compile_definitions(hc_contact PUBLIC HC_HAVE_COLLISION=1)
endif()
