"""ROS-free file I/O: ROS 2 parameter files, rosbag2/MCAP bags, CDR fields, plots."""
