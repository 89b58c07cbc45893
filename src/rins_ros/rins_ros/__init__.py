"""ROS 2 boundary of rins: parameters from the core's specs, message conversions, main()."""
