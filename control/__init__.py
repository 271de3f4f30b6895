"""Controllers. They see the sensor bus, the estimates and the lane preview, never ground truth."""
