"""Fly a 10 m square at 5 m with MAVSDK 4.x (the ctypes `mavsdk` package on PyPI): takeoff, offboard
position setpoints, land. Works against octosim (`octosim run`) and PX4 SITL.

    python fly_square_mavsdk.py [PORT]      # default 14540: the API link of instance 0
"""
import math
import sys
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, PositionNedYaw
from mavsdk.plugins.telemetry import Telemetry

port = int(sys.argv[1]) if len(sys.argv) > 1 else 14540
sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
sdk.add_any_connection("udpin://0.0.0.0:%d" % port)
system = sdk.first_autopilot(10.0)
if system is None:
    sys.exit("no vehicle on UDP %d" % port)
telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
while not telemetry.health_all_ok():
    time.sleep(0.1)

action.set_takeoff_altitude(5.0)
action.arm()
action.takeoff()
while telemetry.position_velocity_ned().position.down_m > -4.7:
    time.sleep(0.05)

offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))  # a setpoint before start (PX4's rule)
offboard.start()
for north, east in [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0)]:
    offboard.set_position_ned(PositionNedYaw(north, east, -5.0, 0.0))
    while True:
        p = telemetry.position_velocity_ned().position
        if math.dist((p.north_m, p.east_m, p.down_m), (north, east, -5.0)) < 0.3:
            break
        time.sleep(0.02)
    print("corner %.0f, %.0f reached: %.2f %.2f %.2f" % (north, east, p.north_m, p.east_m, p.down_m))
offboard.stop()

action.land()
while telemetry.armed():
    time.sleep(0.1)
print("landed, disarmed")
