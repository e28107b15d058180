"""State estimation: trunk pose and twist from VICON, IMU and joint sensors (pure numpy)."""
