"""The web view in a real browser: headless chromium (Debian's, through chromium-driver) loads the
Station page while a PLC runs the simulated demo over Modbus. It must see the state go Idle ->
Execute -> Suspended, the counters rise and the Last scan picture with parts drawn; it saves a
screenshot of each page. Then, over the API, a command is refused in Production and carried out
in Maintenance with the token."""
import json
import os
import sys
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(__file__))
from plc_client import RESET, START, SUSPENDED, Plc  # noqa: E402
from station import BUILD, Station  # noqa: E402

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402

SHOTS = os.path.join(BUILD, "web-screenshots")
TOKEN = "b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e6"


def browser():
    o = webdriver.ChromeOptions()
    o.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1366,768"):
        o.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)


def post(port, body, token=None):
    req = urllib.request.Request("http://127.0.0.1:%d/api/v1/command" % port, data=json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"}, method="POST")
    if token:
        req.add_header("Authorization", "Bearer " + token)
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.load(r)
    except urllib.error.HTTPError as e:
        return e.code, json.load(e)


def main():
    os.makedirs(SHOTS, exist_ok=True)
    # Four parts keep the run short; the shipped cell otherwise.
    with Station({"  part_count: 9": "  part_count: 4"}) as st:
        token_file = os.path.join(st.dir, "web-token")
        with open(os.open(token_file, os.O_WRONLY | os.O_CREAT, 0o600), "w") as f:
            f.write(TOKEN + "\n")
        url = "http://127.0.0.1:%d/" % st.web_port
        d = browser()
        try:
            d.get(url)
            # textContent: the Station page's fields are kept up to date while another tab shows.
            text = lambda id_: d.find_element("id", id_).get_attribute("textContent")  # noqa: E731
            deadline = time.time() + 20
            while text("link") != "live" and time.time() < deadline:
                time.sleep(0.1)
            assert text("link") == "live", "the page never got the live stream"
            assert text("state-name") == "Stopped", text("state-name")

            plc = Plc(st.port)
            assert plc.command(RESET) == 0
            seen = []

            def watch(until, seconds):
                end = time.time() + seconds
                while time.time() < end:
                    s = text("state-name")
                    if not seen or seen[-1] != s:
                        seen.append(s)
                    if s == until:
                        return True
                    plc.heartbeat()
                    time.sleep(0.05)
                return False

            assert watch("Idle", 30), seen
            lit = d.find_elements("css selector", "#packml .state.on")
            assert len(lit) == 1 and lit[0].get_attribute("data-state") == "Idle", "diagram not lit on Idle"
            assert plc.command(START) == 0
            assert watch("Execute", 30), seen
            placed = []
            scan_seen = False
            end = time.time() + 120
            while time.time() < end:
                placed.append(int(text("placed")))
                if not scan_seen and placed[-1] >= 1 and text("state-name") == "Execute":
                    # Last scan, mid-run: its picture and the parts found in it.
                    d.get(url + "#scan")
                    scan_end = time.time() + 20
                    while time.time() < scan_end and not scan_seen:
                        rows = len(d.find_elements("css selector", "#scan-parts tbody tr"))
                        loaded = d.execute_script("const i = document.getElementById('scan-img');"
                                                  "return i.complete ? i.naturalWidth : 0;")
                        scan_seen = rows >= 1 and loaded > 0
                        plc.heartbeat()
                        time.sleep(0.1)
                    assert scan_seen, "no Last scan picture with parts (rows %d, width %d)" % (rows, loaded)
                    d.save_screenshot(os.path.join(SHOTS, "scan.png"))
                    d.get(url + "#station")
                s = text("state-name")
                if seen[-1] != s:
                    seen.append(s)
                if s == "Suspended":
                    break
                plc.heartbeat()
                time.sleep(0.2)
            assert seen[-1] == "Suspended", seen
            assert plc.ir()[0] == SUSPENDED
            for a, b in zip(["Idle", "Execute", "Suspended"], [s for s in seen if s in ("Idle", "Execute", "Suspended")]):
                assert a == b, seen
            assert placed[-1] >= 3 and placed[0] < placed[-1], "counters did not rise: %s" % placed[:3]
            assert text("stop-reason").startswith("3:"), text("stop-reason")  # bin empty
            ir = plc.ir(64)
            # The counters as the PLC reads them (32-bit, high word first): placed 7-8, pushes 62-63.
            assert int(text("placed")) == (ir[7] << 16) | ir[8], (text("placed"), ir[7:9])
            assert text("pushes") == str((ir[62] << 16) | ir[63]), (text("pushes"), ir[62:64])
            charts = d.find_elements("css selector", "#chart-cycle polyline")
            assert charts, "no cycle-time chart"
            d.save_screenshot(os.path.join(SHOTS, "station.png"))

            for page in ("diagnostics", "interface", "configuration", "calibration"):
                d.get(url + "#" + page)
                time.sleep(1.0)
                d.save_screenshot(os.path.join(SHOTS, page + ".png"))
            rows = d.find_elements("css selector", "#config tbody tr")
            assert len(rows) > 50, "configuration page shows %d keys" % len(rows)
        finally:
            d.quit()

        # Who may command, against the running station.
        code, body = post(st.web_port, {"command": "stop"}, TOKEN)
        assert code == 403 and "Production" in body["error"], (code, body)
        assert plc.command(0, mode=2) == 0  # the PLC hands over: Maintenance, no command
        assert plc.ir()[1] == 2
        code, body = post(st.web_port, {"command": "stop"})
        assert code == 401, (code, body)
        code, body = post(st.web_port, {"command": "stop"}, "x" * 32)
        assert code == 401, (code, body)
        code, body = post(st.web_port, {"command": "stop"}, TOKEN)
        assert code == 200 and body["accepted"], (code, body)
        assert plc.wait_state(2, 30), "the web's Stop did not stop the station"
        code, body = post(st.web_port, {"command": "start"}, TOKEN)
        assert code == 409 and "Stopped" in body["error"], (code, body)
        log = st.text()
        assert TOKEN not in log, "the token was logged"
        assert "command stop from 127.0.0.1: accepted" in log, log[-2000:]
        print("web view: states %s, placed %d, screenshots in %s" % (" -> ".join(seen), placed[-1], SHOTS))


if __name__ == "__main__":
    main()
