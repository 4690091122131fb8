"""pickerd driven by pymodbus, a client nobody here wrote: the register map as documented."""
import struct
import sys
import time
import unittest

from pymodbus.client import ModbusTcpClient
from pymodbus.pdu import ExceptionResponse

import station

UNIT = 1
STOPPED, IDLE, EXECUTE, HELD, SUSPENDED = 2, 4, 6, 11, 5
RESET, START, STOP, HOLD = 1, 2, 3, 4


class Plc:
    def __init__(self, port):
        self.c = ModbusTcpClient("127.0.0.1", port=port)
        assert self.c.connect()
        self.seq = self.ir()[2]
        self.beat = 0

    def ir(self, count=33):
        r = self.c.read_input_registers(0, count, slave=UNIT)
        assert not r.isError(), r
        return r.registers

    def di(self):
        r = self.c.read_discrete_inputs(0, 15, slave=UNIT)
        assert not r.isError(), r
        return r.bits[:15]

    def heartbeat(self):
        self.beat = (self.beat + 1) % 65536
        self.c.write_register(8, self.beat, slave=UNIT)

    def command(self, cmd, mode=1):
        self.seq = (self.seq + 1) % 65536
        r = self.c.write_registers(0, [cmd, self.seq, mode], slave=UNIT)
        assert not r.isError(), r
        for _ in range(200):
            regs = self.ir()
            if regs[2] == self.seq:
                return regs[3]
            time.sleep(0.01)
        raise AssertionError("command not acknowledged")

    def gripper(self, cmd, seq):
        self.c.write_registers(6, [cmd, seq], slave=UNIT)
        for _ in range(200):
            regs = self.ir()
            if regs[17] == seq:
                return regs[18]
            time.sleep(0.01)
        raise AssertionError("gripper command not acknowledged")

    def wait_state(self, state, seconds=30, beat=True):
        deadline = time.time() + seconds
        while time.time() < deadline:
            if beat:
                self.heartbeat()
            if self.ir()[0] == state:
                return True
            time.sleep(0.05)
        return False


def u32(regs, i):
    return (regs[i] << 16) | regs[i + 1]


def f32(regs, i):
    return struct.unpack(">f", struct.pack(">HH", regs[i], regs[i + 1]))[0]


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
            while time.time() < deadline and u32(plc.ir(), 7) < 2:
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
