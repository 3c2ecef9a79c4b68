# Host-only C++ (may allocate): the network simulator and the DoS timeline.
