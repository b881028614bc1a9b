hc_add_module(rt
  SOURCES src/status.cpp src/histogram.cpp src/event_ring.cpp src/deadline_monitor.cpp
          src/rt_setup.cpp src/event_logger.cpp
  DEPS Threads::Threads)
