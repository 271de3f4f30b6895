"""The plant runtime: tires, powertrain, actuators, sensors and ground truth.

Keep this file free of imports: `vehicle.bus` is imported by estimators and controllers and
must not pull in MuJoCo or the plant.
"""
