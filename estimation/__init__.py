"""Estimators. They see only the sensor bus (`vehicle.bus`) and the nominal parameters."""
