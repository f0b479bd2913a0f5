"""Design tools: surrogate, diagnosis, inverse design, replay of logged tracks and ROS
bags, animation."""
