"""An exception thrown inside pickerd (by the config's fault injection, as a driver's or the server's
defect would) stops the station with the documented StopReason; pickerd stays up, serves the PLC and
picks again after the documented recovery. docs/faults.md: camera.throw, robot.throw, plc.throw."""
import time
import unittest

import station
from plc_client import Plc, u32, STOPPED, IDLE, EXECUTE, HELD, RESET, START

ABORTED, CLEAR, UNHOLD = 9, 9, 5
CAMERA_FAULT, ROBOT_FAULT, PLC_INTERFACE_FAULT = 25, 9, 28
NO_WATCHDOG = {"  heartbeat_timeout_ms: 1000": "  heartbeat_timeout_ms: 0"}


def placed(plc):
    return u32(plc.ir(), 7)


class ExceptionsInsidePickerd(unittest.TestCase):
    def wait_placed(self, plc, more_than, seconds=60):
        deadline = time.time() + seconds
        while time.time() < deadline and placed(plc) <= more_than:
            time.sleep(0.05)
        return placed(plc) > more_than

    def abort_then_recover(self, replace, reason):
        with station.Station(dict(NO_WATCHDOG, **replace)) as s:
            plc = Plc(s.port)
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE), s.text())
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(ABORTED), s.text())
            self.assertEqual(plc.ir()[4], reason, s.text())
            self.assertIn("fault injection throw_after_ops", s.text())
            self.assertIsNone(s.proc.poll(), "pickerd ended")
            # The documented recovery: Clear, Reset, Start; the injection threw once.
            self.assertEqual(plc.command(CLEAR), 0)
            self.assertTrue(plc.wait_state(STOPPED), s.text())
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE), s.text())
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(self.wait_placed(plc, 0), s.text())
            self.assertEqual(s.terminate(), 0)

    def test_an_exception_in_the_capture_is_a_camera_fault(self):
        self.abort_then_recover({"  capture_timeout_ms: 2000": "  capture_timeout_ms: 2000\n  fault: {throw_after_ops: 1}"},
                                CAMERA_FAULT)

    def test_an_exception_in_a_robot_move_is_a_robot_fault(self):
        # Operation 1 is Reset's move home; 2 the first approach.
        self.abort_then_recover({"  move_timeout_ms: 15000": "  move_timeout_ms: 15000\n  fault: {throw_after_ops: 2}"},
                                ROBOT_FAULT)

    def test_an_exception_in_the_plc_server_holds_and_the_server_serves_again(self):
        replace = dict(NO_WATCHDOG)
        replace["  max_clients: 4"] = "  max_clients: 4\n  fault: {throw_after_requests: 400}"
        with station.Station(replace) as s:
            plc = Plc(s.port)
            self.assertEqual(plc.command(RESET), 0)
            self.assertTrue(plc.wait_state(IDLE), s.text())
            self.assertEqual(plc.command(START), 0)
            self.assertTrue(plc.wait_state(EXECUTE), s.text())
            # Reads until request 400, which throws inside the server: the connection drops (a
            # client that retries on a new connection may see the Held state at once).
            for _ in range(600):
                try:
                    if plc.ir()[0] == HELD:
                        break
                except Exception:  # pymodbus: the reply never came, the connection closed
                    break
            self.assertIsNone(s.proc.poll(), "pickerd ended")
            time.sleep(0.3)
            plc = Plc(s.port)  # the PLC reconnects
            self.assertTrue(plc.wait_state(HELD, seconds=10), s.text())
            self.assertEqual(plc.ir()[4], PLC_INTERFACE_FAULT)
            self.assertIn("the Modbus server threw", s.text())
            before = placed(plc)
            self.assertEqual(plc.command(UNHOLD), 0)
            self.assertTrue(plc.wait_state(EXECUTE), s.text())
            self.assertTrue(self.wait_placed(plc, before), s.text())
            self.assertEqual(s.terminate(), 0)


if __name__ == "__main__":
    unittest.main()
