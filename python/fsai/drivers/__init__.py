"""Drivers: the car's sensors' wire formats into the stack's messages: helios.py (Robosense Helios
16P LiDAR, UDP), pcap.py (its captures), nmea.py (GNSS over NMEA 0183), zed.py (the ZED2/ZED2i
stereo camera as a UVC device), camera_stream.py (side-by-side frames over a local socket). Each
decodes with feed(...) -> messages; a thread class around it does the reading."""
