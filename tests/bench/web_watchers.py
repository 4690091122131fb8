"""Benchmark: does watching the station in a browser slow it? The simulated demo (`picker plc
demo`) runs on the shipped station.yaml with no browser; with N clients that do what the Station
page does over HTTP (the event stream, and the cycles at each new cycle) without a browser's
drawing; with N headless chromium pages (each its own browser, on the Station page, live) at
nice 19; and with the N at normal priority. It prints the demo's cycle and perception figures of
each run side by side. On a station the browsers run on other machines (the operator's panel
PC): the clients show what serving them costs pickerd; the browsers here also take these two
cores from it, less so at nice 19.

usage: /usr/bin/python3 tests/bench/web_watchers.py [BROWSERS=20] [ROUNDS=2]"""
import http.client
import json
import os
import re
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "integration"))
from station import BUILD, Station  # noqa: E402

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402


NICE = os.path.join(BUILD, "chromium-nice19")


def browser(url, niced):
    o = webdriver.ChromeOptions()
    o.binary_location = NICE if niced else "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1366,768",
              "--disable-background-timer-throttling", "--disable-renderer-backgrounding"):
        o.add_argument(a)
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
    d.get(url)
    return d


def page_client(port, stop):
    """The Station page's requests: the event stream, and /api/v1/cycles when the cycle count moves.
    It ends when pickerd does, at the end of the run."""
    try:
        follow(port, stop)
    except OSError:
        pass


def follow(port, stop):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    c.request("GET", "/api/v1/events")
    r = c.getresponse()
    cycles = -1
    while not stop.is_set():
        line = r.fp.readline()
        if not line:
            break
        if line.startswith(b"data: "):
            s = json.loads(line[6:])
            if s["cycles"] != cycles:
                cycles = s["cycles"]
                g = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
                g.request("GET", "/api/v1/cycles")
                g.getresponse().read()
                g.close()
    c.close()


def run(watchers, niced=False, clients=0):
    with Station() as st:
        url = "http://127.0.0.1:%d/" % st.web_port
        drivers = []
        stop = threading.Event()
        threads = [threading.Thread(target=page_client, args=(st.web_port, stop), daemon=True) for _ in range(clients)]
        for t in threads:
            t.start()
        time.sleep(0.5 if clients else 0)
        try:
            for _ in range(watchers):
                drivers.append(browser(url, niced))
            for d in drivers:
                end = time.time() + 30
                while d.find_element("id", "link").text != "live" and time.time() < end:
                    time.sleep(0.1)
            streams = 0
            if watchers or clients:
                import urllib.request
                m = urllib.request.urlopen("http://127.0.0.1:%d/metrics" % st.web_port).read().decode()
                streams = int(re.search(r"^picker_web_streams (\d+)", m, re.M).group(1))
            out = subprocess.run([os.path.join(BUILD, "picker"), "plc", "demo", "--port", str(st.port), "--timeout", "300"],
                                 capture_output=True, text=True).stdout
            placed = [int(d.find_element("id", "placed").text) for d in drivers]
        finally:
            stop.set()
            for d in drivers:
                d.quit()
    cyc = re.search(r"cycle time\s+mean ([0-9.]+) s, p95 ([0-9.]+) s", out)
    per = re.search(r"perception per scan mean ([0-9.]+) ms, p95 ([0-9.]+) ms", out)
    parts = re.search(r"parts placed\s+(\d+)", out)
    return {"watchers": watchers, "niced": niced, "streams": streams, "cycle_mean": float(cyc.group(1)), "cycle_p95": float(cyc.group(2)),
            "perc_mean": float(per.group(1)), "perc_p95": float(per.group(2)), "placed": parts.group(1) if parts else "?",
            "pages_placed": placed}


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    with open(NICE, "w") as f:
        f.write('#!/bin/sh\nexec nice -n 19 /usr/bin/chromium "$@"\n')
    os.chmod(NICE, 0o755)
    for _ in range(rounds):
        for w, niced, clients in ((0, False, 0), (0, False, n), (n, True, 0), (n, False, 0)):
            r = run(w, niced, clients)
            shown = "" if not r["pages_placed"] else ", pages showed placed %d-%d" % (min(r["pages_placed"]), max(r["pages_placed"]))
            what = "%2d page clients       " % clients if clients else \
                "%2d browsers%s" % (w, " at nice 19" if niced else "           ")
            print("%s (streams %2d): cycle mean %.2f s, p95 %.2f s; perception mean %.0f ms, p95 %.0f ms; placed %s%s"
                  % (what, r["streams"], r["cycle_mean"], r["cycle_p95"], r["perc_mean"], r["perc_p95"], r["placed"], shown),
                  flush=True)


if __name__ == "__main__":
    main()
