"""Files in and out: joint logs (CSV, NPZ), ROS 2 bags, and the headless browser."""
