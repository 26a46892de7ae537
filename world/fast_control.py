"""Cheaper, bit-identical replacements of highway-env's per-vehicle hot paths.

On one straight road segment whose lanes run along +x, a lane's local coordinates are
exactly ``(x - x0, y - y0)`` (direction (1, 0): the dot products add exact zeros), so
lane projections need no numpy; ``np.clip`` of a scalar is exactly ``min(max(.))``.
Everything that could round differently (arcsin, arctan, power, 2-vector dot products)
still goes through the same numpy calls as highway-env.  ``tests/world/test_fastroad.py``
checks that a scene evolves bit for bit as with stock highway-env.
"""

from __future__ import annotations

import numpy as np
from highway_env import utils
from highway_env.vehicle.kinematics import Vehicle

_PI_4 = np.pi / 4
_TWO_PI = 2 * np.pi


def _clip(x, lo, hi):
    return min(max(x, lo), hi)


def _wrap_to_pi(x):
    return ((x + np.pi) % _TWO_PI) - np.pi


class FastControlMixin:
    """Mix in before a highway-env ``ControlledVehicle`` subclass."""

    def follow_road(self) -> None:
        lane = self.road.network.get_lane(self.target_lane_index)
        if self.position[0] - lane.start[0] > lane.length - 10.0:  # only near the road's end
            super().follow_road()

    def on_state_update(self) -> None:
        road = self.road
        if not road:
            return
        lanes = road.network.graph["0"]["1"]
        x, y = float(self.position[0]), float(self.position[1])
        best, best_d = 0, None
        for i, lane in enumerate(lanes):
            # StraightLane.distance_with_heading, same operation order
            s = x - lane.start[0]
            r = y - lane.start[1]
            angle = abs(_wrap_to_pi(self.heading - lane.heading))
            d = abs(r) + max(s - lane.length, 0) + max(0 - s, 0) + 1.0 * angle
            if best_d is None or d < best_d:
                best, best_d = i, d
        self.lane_index = ("0", "1", best)
        self.lane = lanes[best]
        if road.record_history:
            self.history.appendleft(self.create_from(self))

    def lane_distance_to(self, vehicle, lane=None) -> float:
        if not vehicle:
            return np.nan
        return (vehicle.position[0] - self.lane.start[0]) - (self.position[0] - self.lane.start[0])

    def steering_control(self, target_lane_index) -> float:
        target_lane = self.road.network.get_lane(target_lane_index)
        lat = self.position[1] - target_lane.start[1]
        lane_future_heading = target_lane.heading
        lateral_speed_command = -self.KP_LATERAL * lat
        heading_command = np.arcsin(_clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1))
        heading_ref = lane_future_heading + _clip(heading_command, -_PI_4, _PI_4)
        heading_rate_command = self.KP_HEADING * _wrap_to_pi(heading_ref - self.heading)
        slip_angle = np.arcsin(_clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1, 1))
        steering_angle = np.arctan(2 * np.tan(slip_angle))
        steering_angle = _clip(steering_angle, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        return float(steering_angle)


class FastIDMMixin(FastControlMixin):
    """IDM acceleration with cheap clips; mix in before ``IDMVehicle``."""

    def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None) -> float:
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None:
            ego_target_speed = _clip(ego_target_speed, 0, ego_vehicle.lane.speed_limit)
        acceleration = self.COMFORT_ACC_MAX * (
            1 - np.power(max(ego_vehicle.speed, 0) / abs(utils.not_zero(ego_target_speed)), self.DELTA)
        )
        if front_vehicle:
            d = front_vehicle.position[0] - ego_vehicle.position[0]
            acceleration -= self.COMFORT_ACC_MAX * np.power(
                self.desired_gap(ego_vehicle, front_vehicle) / utils.not_zero(d), 2)
        return acceleration

    def act(self, action=None):
        # IDMVehicle.act with cheap clips
        if self.crashed:
            return
        action = {}
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
        action["steering"] = _clip(self.steering_control(self.target_lane_index),
                                   -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        front_vehicle, rear_vehicle = self.road.neighbour_vehicles(self, self.lane_index)
        action["acceleration"] = self.acceleration(ego_vehicle=self, front_vehicle=front_vehicle,
                                                   rear_vehicle=rear_vehicle)
        if self.lane_index != self.target_lane_index:
            front_vehicle, rear_vehicle = self.road.neighbour_vehicles(self, self.target_lane_index)
            target_idm_acceleration = self.acceleration(ego_vehicle=self, front_vehicle=front_vehicle,
                                                        rear_vehicle=rear_vehicle)
            action["acceleration"] = min(action["acceleration"], target_idm_acceleration)
        action["acceleration"] = _clip(action["acceleration"], -self.ACC_MAX, self.ACC_MAX)
        Vehicle.act(self, action)
