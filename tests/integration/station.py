"""Starts pickerd on a variant of the shipped station.yaml in a temporary folder (test helper)."""
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time

SOURCE = os.environ.get("PICKER_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("PICKER_BUILD_DIR", os.path.join(SOURCE, "build"))
PICKERD = os.path.join(BUILD, "pickerd")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Station:
    """pickerd in the background; `replace` edits the YAML text (old -> new) before start."""

    def __init__(self, replace=None):
        self.dir = tempfile.mkdtemp(prefix="picker-it-")
        self.port = free_port()
        self.web_port = free_port()
        shutil.copytree(os.path.join(SOURCE, "firmware_cfg", "models"), os.path.join(self.dir, "models"))
        text = open(os.path.join(SOURCE, "firmware_cfg", "station.yaml")).read()
        text = text.replace("  port: 1502", "  port: %d" % self.port)
        text = text.replace("  port: 8080", "  port: %d" % self.web_port)
        text = text.replace("/var/tmp/picker/web-token", os.path.join(self.dir, "web-token"))
        text = text.replace("/var/tmp/picker/scans", os.path.join(self.dir, "scans"))
        for old, new in (replace or {}).items():
            assert old in text, old
            text = text.replace(old, new)
        self.config = os.path.join(self.dir, "station.yaml")
        open(self.config, "w").write(text)
        self.log_path = os.path.join(self.dir, "pickerd.log")
        self.proc = None

    def start(self):
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen([PICKERD, "--config", self.config], stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.time() + 30
        while time.time() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError("pickerd exited early:\n" + self.text())
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return self
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("pickerd did not listen:\n" + self.text())

    def text(self):
        return open(self.log_path).read()

    def terminate(self, timeout=30):
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout=timeout)

    def close(self):
        if self.proc and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
