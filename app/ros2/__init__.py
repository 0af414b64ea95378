"""ROS 2 interoperability without a ROS install: CDR messages, type hashes, rmw_zenoh endpoints, MCAP."""
