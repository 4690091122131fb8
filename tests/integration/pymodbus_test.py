"""pickerd driven by pymodbus, a client nobody here wrote: the register map as documented."""
import sys
import time
import unittest

from pymodbus.pdu import ExceptionResponse

import station
from plc_client import Plc, u32, f32, UNIT, STOPPED, IDLE, EXECUTE, HELD, RESET, START, STOP


class PickerdOverPymodbus(unittest.TestCase):
    def test_normal_run_rejections_gripper_and_floats(self):
        with station.Station() as s:
            plc = Plc(s.port)
            regs = plc.ir()
            self.assertEqual(regs[0], STOPPED)
            self.assertEqual(regs[4], 0)  # no stop reason at boot
            # Start is rejected in Stopped, and changes nothing.
            self.assertEqual(plc.command(START), 1)
            self.assertEqual(plc.ir()[0], STOPPED)
            # An out-of-range value gets exception 03.
            r = plc.c.write_register(0, 42, slave=UNIT)
            self.assertTrue(isinstance(r, ExceptionResponse) and r.exception_code == 3, r)
            r = plc.c.write_register(3, 7, slave=UNIT)  # PartId 7 of 3 parts
            self.assertTrue(isinstance(r, ExceptionResponse) and r.exception_code == 3, r)
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE))
            # Gripper close and open are accepted in Idle.
            self.assertEqual(plc.gripper(2, 1), 0)
            time.sleep(0.2)
            self.assertEqual(plc.gripper(1, 2), 0)
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(EXECUTE))
            # ... and refused while the robot moves.
            self.assertEqual(plc.gripper(2, 3), 1)
            # Parts are counted.
            deadline = time.time() + 60
            while time.time() < deadline and (u32(plc.ir(), 7) < 2 or u32(plc.ir(), 11) < 2):
                plc.heartbeat()
                time.sleep(0.05)
            regs = plc.ir()
            self.assertGreaterEqual(u32(regs, 7), 2)
            self.assertGreaterEqual(u32(regs, 11), 2)
            # The last grasp pose, float32 high word first, lies in the bin (base frame, mm).
            x, y, z = f32(regs, 20), f32(regs, 22), f32(regs, 24)
            self.assertTrue(0 < x < 1000 and -350 < y < 350 and 20 < z < 200, (x, y, z))
            self.assertAlmostEqual(abs(f32(regs, 26)), 180.0, delta=35)  # approach from above
            self.assertGreater(regs[32], 500)  # score
            self.assertTrue(plc.di()[12] and plc.di()[13])  # camera and robot ok
            self.assertEqual(plc.command(STOP), 0)
            self.assertTrue(plc.wait_state(STOPPED))
            self.assertEqual(plc.ir()[4], 1)  # stop commanded
            self.assertEqual(s.terminate(), 0)

    def test_heartbeat_loss_holds(self):
        with station.Station({"  heartbeat_timeout_ms: 1000": "  heartbeat_timeout_ms: 300"}) as s:
            plc = Plc(s.port)
            plc.heartbeat()
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE))
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(EXECUTE))
            # The PLC stops beating.
            self.assertTrue(plc.wait_state(HELD, seconds=20, beat=False), plc.ir()[:6])
            regs = plc.ir()
            self.assertEqual(regs[4], 5)  # PLC heartbeat lost
            self.assertEqual(regs[5], 4)
            self.assertTrue(plc.di()[2])  # Held bit
            self.assertIn("PLC heartbeat lost", s.text())
            self.assertEqual(s.terminate(), 0)


if __name__ == "__main__":
    sys.argv[1:1] = ["-v"]
    unittest.main()
