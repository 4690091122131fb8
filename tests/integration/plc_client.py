"""The PLC side over pymodbus, as the register map documents it (test helper)."""
import struct
import time

from pymodbus.client import ModbusTcpClient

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
