"""The estimator's car-following model (thesis eq. 4.9-4.14 and eq. 4.21).

The base-driver model is defined once in `models.car_following` (the true front driver in
`world.car_following_laws` uses the same definition, as the plant and the estimators share
`models.params`); this module is the estimation stack's import point for it. See
docs/car-following.md for the corrections (k_d0 placement, negative weightings) and the chosen
schedule constants.
"""

from mjdrive.models.car_following import (
    CarFollowingParams,
    desired_acceleration,
    desired_acceleration_scalar,
    distance_error,
    distance_gain,
    distance_gain_base,
    free_road_acceleration,
    idm_acceleration,
    idm_acceleration_scalar,
    velocity_gain,
    velocity_gain_base,
)

__all__ = [
    "CarFollowingParams",
    "desired_acceleration",
    "desired_acceleration_scalar",
    "distance_error",
    "distance_gain",
    "distance_gain_base",
    "free_road_acceleration",
    "idm_acceleration",
    "idm_acceleration_scalar",
    "velocity_gain",
    "velocity_gain_base",
]
