"""One picking run on the real-backend code paths, driven over Modbus as the demo is: camera `file`
(a recorded simulator bin), robot `dds` (picker-robot-sim in its own process, over loopback),
gripper `can` (the simulated CANopen node on the in-process bus), telemetry on DDS. Then the
robot process is killed: RobotLost and Aborted within a second; started again, Clear and Reset
bring the station back without restarting pickerd."""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import station
from plc_client import Plc, u32, IDLE, EXECUTE, RESET, START

# DDS pinned to loopback with unicast discovery, so the test needs no multicast from the host's
# network (a CI machine may have none); a developer may set their own CYCLONEDDS_URI.
os.environ.setdefault(
    "CYCLONEDDS_URI",
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>")

ABORTED, COMPLETE, STOPPED = 9, 17, 2
CLEAR = 9
ROBOT_LOST = 22
PICKER = os.path.join(station.BUILD, "picker")
ROBOT_SIM = os.path.join(station.BUILD, "picker-robot-sim")


class RealBackends(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="picker-rb-")
        self.bin = os.path.join(self.tmp, "bin")
        subprocess.run([PICKER, "sim", "scene", "--out", self.bin, "--seed", "4"], check=True,
                       stdout=subprocess.DEVNULL)
        self.domain = 150 + os.getpid() % 80
        self.ns = "it%d" % os.getpid()
        self.robot = None

    def start_robot(self, config):
        self.robot_log = open(os.path.join(self.tmp, "robot-sim.log"), "a")
        self.robot = subprocess.Popen([ROBOT_SIM, "--config", config, "--time-scale", "4"],
                                      stdout=self.robot_log, stderr=subprocess.STDOUT)

    def tearDown(self):
        if self.robot and self.robot.poll() is None:
            self.robot.kill()
            self.robot.wait()

    def test_picking_run_then_robot_lost_and_recovered(self):
        replace = {
            "camera:\n  backend: sim": "camera:\n  backend: file\n  file: {path: %s, loop: true}" % self.bin,
            "robot:\n  backend: sim": "robot:\n  backend: dds\n  dds: {domain_id: %d, namespace: %s, deadline_ms: 300}"
                                      % (self.domain, self.ns),
            "gripper:\n  backend: sim": "gripper:\n  backend: can\n  can: {interface: sim, node_id: 12}",
            "  heartbeat_timeout_ms: 1000": "  heartbeat_timeout_ms: 0",
            "diagnostics:": "telemetry: {dds: true, domain_id: %d, period_ms: 200}\n\ndiagnostics:" % self.domain,
        }
        with station.Station(replace=replace) as s:
            self.start_robot(s.config)
            plc = Plc(s.port)
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE, 30), s.text())
            plc.c.write_register(4, 3, slave=1)  # TargetCount
            started = time.time()
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(COMPLETE, 180), s.text())
            regs = plc.ir()
            placed, failed = u32(regs, 7), u32(regs, 9)
            run_s = time.time() - started
            self.assertEqual(placed, 3, s.text())
            print("3 parts placed in %.1f s wall (robot at time scale 4), %d failed grasps, last cycle %d ms, "
                  "perception %d ms" % (run_s, failed, regs[14], regs[15]))
            log = s.text()
            self.assertIn("dds: robot state on rt/%s/robot_state" % self.ns, log)
            self.assertIn("can: node 12 operational on in-process CAN", log)

            # Telemetry: a line controller sees this station's counters.
            out = subprocess.run([PICKER, "telemetry", "--domain", str(self.domain), "--station", "sim-cell-1",
                                  "--count", "1", "--timeout-s", "10"], check=True, capture_output=True, text=True)
            t = json.loads(out.stdout.splitlines()[0])
            self.assertEqual(t["station"], "sim-cell-1")
            self.assertEqual(t["state_name"], "Complete")
            self.assertEqual(t["parts_placed"], 3)
            self.assertEqual(len(t["tcp"]["position_mm"]), 3)

            # The robot dies in the middle of a run: RobotLost, Aborted, within a second.
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE, 30), s.text())
            plc.c.write_register(4, 0, slave=1)
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(EXECUTE, 30), s.text())
            time.sleep(1.0)
            self.robot.send_signal(signal.SIGKILL)
            self.robot.wait()
            killed = time.time()
            while time.time() - killed < 5 and plc.ir()[0] != ABORTED:
                time.sleep(0.01)
            lost_s = time.time() - killed
            regs = plc.ir()
            self.assertEqual(regs[0], ABORTED, s.text())
            self.assertEqual(regs[4], ROBOT_LOST, s.text())
            self.assertLess(lost_s, 1.0)
            print("robot process killed: Aborted with RobotLost after %.0f ms" % (lost_s * 1000))

            # Back again without restarting pickerd.
            self.start_robot(s.config)
            self.assertEqual(plc.command(CLEAR), 0)
            self.assertTrue(plc.wait_state(STOPPED, 30), s.text())
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE, 30), s.text())
            self.assertEqual(s.terminate(), 0)


if __name__ == "__main__":
    unittest.main(verbosity=2, argv=[sys.argv[0]])
