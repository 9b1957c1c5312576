"""The numerical core: parameters, friction law, model, integrators, batch path, metrics.  No ROS, no controllers."""
