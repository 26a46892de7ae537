"""The physical facts of the road and its vehicles that several modules use, each defined once here.

highway-env defines the lane width (``StraightLane.DEFAULT_WIDTH``) and a car's size (``Vehicle.LENGTH``,
``Vehicle.WIDTH``); they are restated here, checked equal to highway-env's by a test
(``tests/world/test_dimensions.py``), so that the twin world and the coordinator, which import no simulator,
read the same values.  Compiled kernels get them as parameters (a constant imported into a cached numba
kernel would go stale), and ``tests/test_literals.py`` keeps their literals from coming back elsewhere.
"""

LANE_WIDTH = 4.0  # [m] highway-env's StraightLane.DEFAULT_WIDTH
VEHICLE_LENGTH = 5.0  # [m] highway-env's Vehicle.LENGTH: every car of the world, stalled ones included
VEHICLE_WIDTH = 2.0  # [m] highway-env's Vehicle.WIDTH
DEFAULT_FREQUENCY = 15  # [Hz] a scenario's decision (= simulation) rate unless its file sets another
CAV_ACC_MAX = 5.0  # [m/s^2] a CAV's largest commanded acceleration (world.vehicles.CavMixin)
CAV_BRAKE_MAX = 8.0  # [m/s^2] a CAV's emergency brake; the shield may assume no more (world.shield)
HDV_ACC_MAX = 6.0  # [m/s^2] highway-env's IDMVehicle.ACC_MAX: the clip of every HDV's acceleration, braking too
IDM_DEFAULTS = {"a": 3.0, "b": 5.0, "s0": 10.0, "T": 1.5, "delta": 4.0}  # highway-env's IDMVehicle: COMFORT_ACC_MAX,
# -COMFORT_ACC_MIN, DISTANCE_WANTED (including a car's length), TIME_WANTED, DELTA
