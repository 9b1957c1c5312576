"""The ROS shell: the plant, recorder, player and Rerun-bridge nodes, their runtime and supervision.  Imports no controller."""
