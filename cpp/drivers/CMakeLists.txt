# The car's sensor drivers whose bytes are many: the Robosense Helios 16P LiDAR's UDP packets.
add_library(fsai_drivers STATIC
  helios_config.cpp
  helios_decoder.cpp
  helios_protocol.cpp
  helios_scan.cpp)
fsai_set_options(fsai_drivers)
target_link_libraries(fsai_drivers PRIVATE fsai_common)
