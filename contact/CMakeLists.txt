hc_add_module(contact SOURCES src/lcp.cpp DEPS hc::rt hc::sim)
