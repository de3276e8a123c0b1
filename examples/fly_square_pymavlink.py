# Fly a 10 m square at 5 m with pymavlink (octosim, or PX4 SITL). Usage: python fly_square_pymavlink.py [PORT]
import math, sys
from pymavlink import mavutil
m = mavutil.mavlink_connection("udpin:127.0.0.1:%s" % (sys.argv[1] if len(sys.argv) > 1 else 14540)); m.wait_heartbeat()
def cmd(c, *p): m.mav.command_long_send(m.target_system, 1, c, 0, *(list(p) + [0] * (7 - len(p)))); m.recv_match(type="COMMAND_ACK", condition="COMMAND_ACK.command==%d" % c, blocking=True)
def fly_to(x, y, z):  # stream the setpoint (PX4 wants > 2 Hz) until within 0.3 m
    while True:
        m.mav.set_position_target_local_ned_send(0, m.target_system, 1, 1, 3576, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)
        p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True)
        if math.dist((p.x, p.y, p.z), (x, y, z)) < 0.3: return print("reached %.2f %.2f %.2f" % (p.x, p.y, p.z))
cmd(400, 1); m.mav.set_position_target_local_ned_send(0, m.target_system, 1, 1, 3576, 0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0); cmd(176, 1, 6)  # arm, a setpoint, OFFBOARD
for x, y in [(0, 0), (10, 0), (10, 10), (0, 10), (0, 0)]: fly_to(x, y, -5)
cmd(21); m.recv_match(type="HEARTBEAT", condition="HEARTBEAT.base_mode & 128 == 0", blocking=True); print("landed, disarmed")
