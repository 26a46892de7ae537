"""world.dimensions restates highway-env's lane width and car size and defines the CAV limits and the rate:
each copy equals its source, and the shield cannot assume a brake the CAVs do not have."""

import msgspec
import pytest
from highway_env.road.lane import StraightLane
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from agents.tricod import twin_kernel
from world import dimensions as D
from world import levelk
from world.scenario_config import ScenarioConfig
from world.shield import DEFAULT_SHIELD, load_shield
from world.typed_config import ConfigError
from world.vehicles import PlatoonVehicle, StalledVehicle


def test_the_dimensions_are_highway_envs():
    assert D.LANE_WIDTH == StraightLane.DEFAULT_WIDTH
    assert (D.VEHICLE_LENGTH, D.VEHICLE_WIDTH) == (Vehicle.LENGTH, Vehicle.WIDTH)
    assert (StalledVehicle.LENGTH, StalledVehicle.WIDTH) == (D.VEHICLE_LENGTH, D.VEHICLE_WIDTH)
    assert levelk.ACC_MAX == D.HDV_ACC_MAX == IDMVehicle.ACC_MAX
    idm = IDMVehicle
    assert D.IDM_DEFAULTS == {"a": idm.COMFORT_ACC_MAX, "b": -idm.COMFORT_ACC_MIN, "delta": idm.DELTA,
                              "s0": idm.DISTANCE_WANTED, "T": idm.TIME_WANTED}


def test_the_cav_limits_and_the_rate_have_one_source():
    assert (PlatoonVehicle.ACC_MAX, PlatoonVehicle.BRAKE_MAX) == (D.CAV_ACC_MAX, D.CAV_BRAKE_MAX)
    p = DEFAULT_SHIELD.kernel_params  # the kernel gets the limits as parameters
    assert (p[twin_kernel.P_CAV_ACC], p[twin_kernel.P_CAV_LIMIT]) == (D.CAV_ACC_MAX, D.CAV_BRAKE_MAX)
    rate = next(f.default for f in msgspec.structs.fields(ScenarioConfig) if f.name == "frequency")
    assert rate == D.DEFAULT_FREQUENCY


def test_the_shield_cannot_assume_more_braking_than_a_cav_has(tmp_path):
    f = tmp_path / "shield.yaml"
    f.write_text(f"cav_brake_max: {D.CAV_BRAKE_MAX + 1}\n")
    with pytest.raises(ConfigError, match=r"shield.yaml.*cav_brake_max.*more than a CAV can brake"):
        load_shield(f)
