"""The ROS wing: `tracekb ros`, rosprolog's services over the engine or the HTTP client.

Only `node` imports rospy; `backends`, `queries` and `encoding` are ROS-free, for a ROS 2
node to share.  `install` (run by make) makes Debian's ROS importable from the venv.
"""
