#!/usr/bin/python3
"""Soak: pickerd on the simulated cell for PICKS picks on the accelerated clock, as a PLC runs it.

The PLC side: a writer that beats the heartbeat, sends Reset and Start, exchanges the bin (coil
BinExchanged) each time the station suspends with the bin empty (or with parts it cannot pick,
counted apart), and every HOLD_EVERY picks sends
Hold and Unhold; four pollers read every status register meanwhile. It prints the resident memory
and open descriptors of pickerd at the first mark and at the end, every command written against
every command acknowledged, the scan archive against diagnostics.max_scans, and the command-to-
state latency. Exit status 1 when a command is lost, the archive overflows, descriptors grow, or
(from 10,000 picks on) memory grows by more than 1 MB.

usage: soak.py PICKS [--time-scale S]
"""
import argparse
import os
import statistics
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
import station  # noqa: E402
from plc_client import Plc, u32, UNIT, IDLE, EXECUTE, HELD, SUSPENDED, RESET, START, STOP, HOLD  # noqa: E402

UNHOLD = 5
BIN_EXCHANGED_COIL = 9
BIN_EMPTY = 3
# A bin the station cannot finish: parts seen but none graspable, or contents not recognized. A PLC
# has it exchanged (or shaken) as it would an empty one; the soak counts these apart.
NO_GRASPABLE_PART = 21
CONTENTS_NOT_RECOGNIZED = 23
STALL_S = 120  # no pick for this long in Execute or Suspended is a failure, not a wait
HOLD_EVERY = 50
MAX_SCANS = 20


def proc_figures(pid):
    rss_kb = 0
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss_kb = int(line.split()[1])
    return rss_kb, len(os.listdir("/proc/%d/fd" % pid))


def poller(port, stop, counts, index):
    from pymodbus.client import ModbusTcpClient
    # From addresses of their own, readers only: plc.writers names the writer's.
    c = ModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.%d" % (index + 2), 0))
    c.connect()
    while not stop.is_set():
        r = c.read_input_registers(0, 35, slave=UNIT)
        d = c.read_discrete_inputs(0, 15, slave=UNIT)
        counts[index][0 if (not r.isError() and not d.isError()) else 1] += 1
        time.sleep(0.02)
    c.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("picks", type=int)
    ap.add_argument("--time-scale", type=float, default=20)
    a = ap.parse_args()
    s = station.Station({"  time_scale: 4": "  time_scale: %g" % a.time_scale,
                         "  max_scans: 50": "  max_scans: %d" % MAX_SCANS,
                         "  heartbeat_timeout_ms: 1000": "  heartbeat_timeout_ms: 3000",
                         "  max_clients: 4": "  max_clients: 6",
                         "  writers: []": "  writers: [127.0.0.1]"})
    s.start()
    pid = s.proc.pid
    plc = Plc(s.port)
    written = acked = 0
    latencies = []

    def command(cmd, want):
        nonlocal written, acked
        written += 1
        t0 = time.monotonic()
        if plc.command(cmd) != 0:
            raise SystemExit("command %d refused in state %d" % (cmd, plc.ir()[0]))
        acked += 1
        if not plc.wait_state(want, 60):
            raise SystemExit("state %d not reached after command %d:\n%s" % (want, cmd, s.text()[-3000:]))
        latencies.append((time.monotonic() - t0) * 1000)

    stop = threading.Event()
    counts = [[0, 0] for _ in range(4)]
    pollers = [threading.Thread(target=poller, args=(s.port, stop, counts, i)) for i in range(4)]
    for t in pollers:
        t.start()
    t_start = time.monotonic()
    exchanges = 0
    unfinished = {NO_GRASPABLE_PART: 0, CONTENTS_NOT_RECOGNIZED: 0}
    last_pick_at, last_placed = time.monotonic(), -1
    mark = min(1000, max(1, a.picks // 10))
    first = last = None
    next_hold = HOLD_EVERY
    try:
        command(RESET, IDLE)
        command(START, EXECUTE)
        while True:
            plc.heartbeat()
            regs = plc.ir(35)
            placed = u32(regs, 7)
            if first is None and placed >= mark:
                first = (placed, proc_figures(pid))
            if placed >= a.picks:
                break
            if placed != last_placed:
                last_pick_at, last_placed = time.monotonic(), placed
            elif time.monotonic() - last_pick_at > STALL_S:
                raise SystemExit("no pick for %d s: state %d, StopReason %d:\n%s"
                                 % (STALL_S, regs[0], regs[4], s.text()[-3000:]))
            if regs[0] == SUSPENDED and regs[4] in (BIN_EMPTY, NO_GRASPABLE_PART, CONTENTS_NOT_RECOGNIZED):
                if regs[4] in unfinished:
                    unfinished[regs[4]] += 1
                plc.c.write_coil(BIN_EXCHANGED_COIL, True, slave=UNIT)
                exchanges += 1
                deadline = time.time() + 30
                while plc.ir()[0] == SUSPENDED and time.time() < deadline:
                    plc.heartbeat()
                    time.sleep(0.02)
            elif regs[0] == EXECUTE and placed >= next_hold:
                next_hold += HOLD_EVERY
                command(HOLD, HELD)
                command(UNHOLD, EXECUTE)
            elif regs[0] not in (EXECUTE, SUSPENDED, 10, 12, 13, 14):  # Holding, Unholding, Suspending, Unsuspending
                raise SystemExit("unexpected state %d, StopReason %d:\n%s" % (regs[0], regs[4], s.text()[-3000:]))
            time.sleep(0.05)
        last = (placed, proc_figures(pid))
        regs = plc.ir(35)
        command(STOP, 2)
    finally:
        stop.set()
        for t in pollers:
            t.join()
    wall = time.monotonic() - t_start
    rc = s.terminate()
    scans = len(os.listdir(os.path.join(s.dir, "scans"))) if os.path.isdir(os.path.join(s.dir, "scans")) else 0
    failed, bins = u32(regs, 9), u32(regs, 33)
    latencies.sort()
    p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
    reads = sum(c[0] for c in counts)
    read_errors = sum(c[1] for c in counts)
    print("soak: %d picks placed, %d failed, %d bins exchanged (%d written), %.0f s wall, %.2f s per pick"
          % (last[0], failed, bins, exchanges, wall, wall / max(1, last[0])))
    print("bins left with parts in them: %d with none graspable (StopReason 21), %d not recognized (23)"
          % (unfinished[NO_GRASPABLE_PART], unfinished[CONTENTS_NOT_RECOGNIZED]))
    print("memory: RSS %d kB at pick %d, %d kB at pick %d (%+d kB); open fds %d, %d (%+d)"
          % (first[1][0], first[0], last[1][0], last[0], last[1][0] - first[1][0], first[1][1], last[1][1],
             last[1][1] - first[1][1]))
    print("commands: %d written, %d acknowledged; command to state: median %.0f ms, p99 %.0f ms, max %.0f ms"
          % (written, acked, statistics.median(latencies), p99, latencies[-1]))
    print("pollers: 4, %d reads, %d errors; scans kept %d (diagnostics.max_scans %d); pickerd exit %d"
          % (reads, read_errors, scans, MAX_SCANS, rc))
    bad = []
    if acked != written:
        bad.append("commands lost")
    if scans > MAX_SCANS:
        bad.append("archive over max_scans")
    if last[1][1] > first[1][1]:
        bad.append("descriptors grew")
    if a.picks >= 10000 and last[1][0] - first[1][0] > 1024:
        bad.append("memory grew by more than 1 MB")
    if read_errors or rc != 0 or bins != exchanges:
        bad.append("read errors, a bad exit or a bin exchange not counted")
    if bad:
        print("FAIL: " + ", ".join(bad))
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
