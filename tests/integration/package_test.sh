#!/usr/bin/env bash
# The Debian package, installed with apt on this host (root only; skipped elsewhere with the reason):
# lintian clean, systemd-analyze verify and security, the installed pickerd answers mbpoll as the
# service would run it (user picker, CAP_NET_BIND_SERVICE only, port 502, sd_notify READY and
# WATCHDOG), SIGTERM exits 0, an edited conffile survives reinstall and upgrade, purge leaves the
# file tree as it was.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  echo "SKIP: installing a package needs root and apt-get"; exit 77
fi
if dpkg-query -W -f='${Status}' picker 2>/dev/null | grep -q installed; then
  echo "FAIL: a picker package is installed on this host already; purge it first (apt-get purge picker)"
  exit 1
fi
work=$(mktemp -d)
chmod 0755 "$work"
pid=
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null || true
  [ -n "${notify_pid:-}" ] && kill "$notify_pid" 2>/dev/null || true
  if dpkg-query -W -f='${Status}' picker 2>/dev/null | grep -q installed; then dpkg --purge picker >/dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; [ -f "$work/log" ] && tail -n 20 "$work/log"; exit 1; }
export DEBIAN_FRONTEND=noninteractive

# Build the package from the build tree.
cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/deb" > "$work/cpack.log" 2>&1 || { cat "$work/cpack.log"; fail "cpack"; }
deb=$(ls "$work"/deb/picker_*_amd64.deb)
echo "package: $(basename "$deb") ($(du -k "$deb" | cut -f1) KiB)"
depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends"
echo "$depends" | grep -q "libpcl-" || fail "Depends not computed from the shared libraries (no libpcl): $depends"
echo "$depends" | grep -q "libmodbus5" || fail "Depends lacks libmodbus5: $depends"
dpkg-deb -c "$deb" > "$work/contents"
for f in ./usr/sbin/pickerd ./usr/bin/picker ./usr/bin/picker-robot-sim ./usr/share/man/man1/picker-robot-sim.1.gz \
         ./usr/share/doc/picker/robot-link.md ./etc/picker/station.yaml ./lib/systemd/system/pickerd.service \
         ./usr/share/picker/models/cheese_bobbin.ply ./usr/share/man/man8/pickerd.8.gz ./usr/share/man/man1/picker.1.gz \
         ./usr/share/doc/picker/copyright ./usr/share/doc/picker/changelog.Debian.gz ./usr/share/doc/picker/plc-interface.md; do
  grep -q " $f\$" "$work/contents" || fail "package lacks $f"
done
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles | grep -qx /etc/picker/station.yaml || fail "station.yaml is not a conffile"

echo "--- lintian"
lintian --fail-on error,warning --info "$deb" | tee "$work/lintian" || fail "lintian reports errors or unjustified warnings"

# The dependencies first, so that the file lists compare the package alone.
apt-get install -y -q "$deb" > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "apt-get install (dependencies)"; }
dpkg --purge picker > /dev/null
snapshot() {
  find /etc /usr /var/lib /opt /srv /lib/systemd -xdev \
    \( -path /var/lib/dpkg -o -path /var/lib/apt -o -path /etc/ld.so.cache -o -name __pycache__ \) -prune -o -print 2>/dev/null | sort
  getent passwd picker || true
  getent group picker || true
}
snapshot > "$work/before"

echo "--- install"
apt-get install -y -q "$deb" > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "apt-get install"; }
getent passwd picker > /dev/null || fail "postinst created no user picker"
[ "$(stat -c %U /var/lib/picker)" = picker ] || fail "/var/lib/picker not owned by picker"
/usr/sbin/pickerd --config /etc/picker/station.yaml --check || fail "installed config invalid"
[ "$(stat -c '%U %a' /var/lib/picker/web-token)" = "picker 600" ] || fail "web token: $(stat -c '%U %a' /var/lib/picker/web-token 2>&1)"
token=$(cat /var/lib/picker/web-token)
[ ${#token} -ge 32 ] || fail "web token only ${#token} characters"
grep -q "$token" "$work/apt.log" && fail "postinst printed the web token"
grep -q "^  token_file: /var/lib/picker/web-token" /etc/picker/station.yaml || fail "the installed conffile does not name the token"
grep -A3 "^web:" /etc/picker/station.yaml | grep -q "bind_address: 127.0.0.1" || fail "the installed web view is not on this machine only"
# The conveyor station's vision, installed: its conffile, its model, a belt image.
for f in /etc/picker/conveyor.yaml /etc/picker/conveyor-calibration.yaml; do
  dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles | grep -qx "$f" || fail "$f is not a conffile"
done
/usr/sbin/pickerd --check --config /etc/picker/conveyor.yaml || fail "the installed conveyor station's file is not valid"
picker sim conveyor --out "$work/belt" --seed 5 --count 1 > /dev/null || fail "installed picker sim conveyor"
picker detect --image "$work/belt/images/000000.png" --config /etc/picker/conveyor.yaml --json "$work/belt/found.json" \
  || fail "installed picker detect"
/usr/bin/python3 -c "import json,sys; t=json.load(open(sys.argv[1])); f=json.load(open(sys.argv[2])); \
assert len(f['bits']) == len(t['images'][0]['bits']) > 0, (len(f['bits']), len(t['images'][0]['bits']))" \
  "$work/belt/truth.json" "$work/belt/found.json" || fail "installed picker detect found another count of bits"

echo "--- systemd-analyze"
systemd-analyze verify /lib/systemd/system/pickerd.service || fail "systemd-analyze verify"
exposure=$(systemd-analyze security --offline=yes /lib/systemd/system/pickerd.service 2>&1 | sed -n 's/.*Overall exposure level for pickerd.service: \([0-9.]*\).*/\1/p')
echo "exposure: $exposure"
[ -n "$exposure" ] && awk "BEGIN{exit !($exposure <= 3.0)}" || fail "exposure '$exposure' over 3.0"

echo "--- run as the service does"
# A notify socket standing in for systemd's: collects every datagram pickerd sends.
/usr/bin/python3 - "$work/notify" "$work/notify.log" <<'PY' &
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1]); os.chmod(sys.argv[1], 0o777)
with open(sys.argv[2], "a", buffering=1) as out:
    while True:
        out.write(s.recv(4096).decode().replace("\n", " ") + "\n")
PY
notify_pid=$!
for _ in $(seq 1 50); do [ -S "$work/notify" ] && break; sleep 0.1; done
NOTIFY_SOCKET="$work/notify" WATCHDOG_USEC=600000 \
  setpriv --reuid=picker --regid=picker --init-groups --no-new-privs \
          --inh-caps=-all,+net_bind_service --ambient-caps=-all,+net_bind_service --bounding-set=-all,+net_bind_service \
          /usr/sbin/pickerd --config /etc/picker/station.yaml > "$work/log" 2>&1 &
pid=$!
mb() { mbpoll -m tcp -a 1 -p 502 -0 -1 "$@" 127.0.0.1; }
ir() { mb -t 3 -r "$1" -c 1 | sed -n 's/^\[[0-9]*\]:[[:space:]]*//p'; }
for _ in $(seq 1 100); do mb -t 3 -r 0 -c 1 > /dev/null 2>&1 && break; sleep 0.1; done
[ "$(ir 0)" = 2 ] || fail "installed pickerd does not answer on port 502 in Stopped"
# The web view, from the installed pages; in Production it refuses even the right token.
web=$(/usr/bin/python3 - "$token" <<'PY'
import json, sys, urllib.error, urllib.request
status = json.load(urllib.request.urlopen("http://127.0.0.1:8080/api/v1/status", timeout=5))
page = urllib.request.urlopen("http://127.0.0.1:8080/", timeout=5).read().decode()
req = urllib.request.Request("http://127.0.0.1:8080/api/v1/command", data=b'{"command":"reset"}', method="POST",
                             headers={"Authorization": "Bearer " + sys.argv[1]})
try:
    urllib.request.urlopen(req, timeout=5)
    code = 200
except urllib.error.HTTPError as e:
    code = e.code
print(status["state"]["name"], "packml" in page, code)
PY
) || fail "the web view does not answer on port 8080"
[ "$web" = "Stopped True 403" ] || fail "web view: $web (expected: Stopped True 403)"
mbpoll -m tcp -a 1 -p 502 -0 -1 -t 4 -r 0 127.0.0.1 1 1 1 > /dev/null || fail "write Reset"
for _ in $(seq 1 100); do [ "$(ir 0)" = 4 ] && break; sleep 0.1; done
[ "$(ir 0)" = 4 ] || fail "Reset did not reach Idle"
sleep 0.5
grep -q "READY=1" "$work/notify.log" || fail "no READY=1 on the notify socket"
[ "$(grep -c WATCHDOG=1 "$work/notify.log")" -ge 2 ] || fail "fewer than 2 WATCHDOG=1 in $(cat "$work/notify.log")"
grep -q "CapAmb:.*0000000000000400" /proc/$pid/status || fail "ambient capabilities not CAP_NET_BIND_SERVICE alone: $(grep Cap /proc/$pid/status)"
[ "$(stat -c %U /proc/$pid)" = picker ] || fail "pickerd not running as picker"
kill -TERM "$pid"
wait "$pid" || fail "SIGTERM: exit status $?"
pid=
grep -q "stopped in state" "$work/log" || fail "no clean-stop line"
grep -q "STOPPING=1" "$work/notify.log" || fail "no STOPPING=1"
echo "notify: $(sort "$work/notify.log" | uniq -c | tr -s ' ' | tr '\n' ';')"

echo "--- the installed conffile takes commands from this machine only, until plc.writers names the PLC"
# Two network namespaces joined by a veth pair: the station at 10.231.0.1, a PLC at 10.231.0.2.
st=pkst$$; pl=pkpl$$
cleanup_net() { ip netns del "$st" 2>/dev/null || true; ip netns del "$pl" 2>/dev/null || true; }
trap 'cleanup_net; cleanup' EXIT
if ! { ip netns add "$st" && ip netns add "$pl"; } 2>/dev/null; then
  echo "SKIP this section: no network namespaces here (ip netns add needs CAP_SYS_ADMIN)"
  cleanup_net
else
ip link add "v$st" netns "$st" type veth peer name "v$pl" netns "$pl" || fail "ip link add veth"
ip -n "$st" addr add 10.231.0.1/30 dev "v$st"; ip -n "$pl" addr add 10.231.0.2/30 dev "v$pl"
for n in "$st" "$pl"; do ip -n "$n" link set lo up; done
ip -n "$st" link set "v$st" up; ip -n "$pl" link set "v$pl" up
from() { local ns=$1 host=$2; shift 2; ip netns exec "$ns" mbpoll -m tcp -a 1 -p 502 -0 -1 "$@" "$host"; }
# Reset, CmdSeq 1, Production into holding registers 0..2.
reset_from() { ip netns exec "$1" mbpoll -m tcp -a 1 -p 502 -0 -1 -t 4 -r 0 "$2" 1 1 1; }
state_from() { from "$1" "$2" -t 3 -r 0 -c 1 | sed -n 's/^\[[0-9]*\]:[[:space:]]*//p'; }
serve() {  # config file: the installed pickerd in the station's namespace
  ip netns exec "$st" /usr/sbin/pickerd --config "$1" > "$work/log" 2>&1 &
  pid=$!
  for _ in $(seq 1 100); do from "$pl" 10.231.0.1 -t 3 -r 0 -c 1 > /dev/null 2>&1 && break; sleep 0.1; done
}
grep -q "^  writers: \[\]" /etc/picker/station.yaml || fail "the installed conffile does not say plc.writers: []"
grep -q "^  bind_address: 0.0.0.0" /etc/picker/station.yaml || fail "the installed conffile does not listen on every interface"
serve /etc/picker/station.yaml
[ "$(state_from "$pl" 10.231.0.1)" = 2 ] || fail "a read from the network does not work"
if reset_from "$pl" 10.231.0.1 > "$work/refused" 2>&1; then fail "a write from 10.231.0.2 was taken"; fi
grep -q "Illegal function" "$work/refused" || fail "the refused write got no exception 01: $(tail -n 2 "$work/refused")"
sleep 0.3
[ "$(state_from "$pl" 10.231.0.1)" = 2 ] || fail "a refused write changed the state"
grep -q "write refused from 10.231.0.2: not in plc.writers" "$work/log" || fail "no log line for the refused write"
reset_from "$st" 127.0.0.1 > /dev/null || fail "a write from the station itself was refused"
for _ in $(seq 1 100); do [ "$(state_from "$pl" 10.231.0.1)" = 4 ] && break; sleep 0.1; done
[ "$(state_from "$pl" 10.231.0.1)" = 4 ] || fail "Reset from the station itself did not reach Idle"
kill -TERM "$pid"; wait "$pid" || fail "SIGTERM: exit status $?"; pid=
# Commissioning, as docs/packaging.md says it: name the PLC.
sed 's/^  writers: \[\]/  writers: [10.231.0.2]/' /etc/picker/station.yaml > "$work/commissioned.yaml"
chmod 0644 "$work/commissioned.yaml"
serve "$work/commissioned.yaml"
reset_from "$pl" 10.231.0.1 > /dev/null || fail "a write from the named PLC was refused"
for _ in $(seq 1 100); do [ "$(state_from "$pl" 10.231.0.1)" = 4 ] && break; sleep 0.1; done
[ "$(state_from "$pl" 10.231.0.1)" = 4 ] || fail "Reset from the named PLC did not reach Idle"
kill -TERM "$pid"; wait "$pid" || fail "SIGTERM: exit status $?"; pid=
cleanup_net
echo "refused from the network, taken from this machine and, once named, from the PLC"
fi

echo "--- conffile kept on reinstall and upgrade"
sed -i 's/  name: sim-cell-1/  name: edited-cell/' /etc/picker/station.yaml
apt-get install -y -q --reinstall "$deb" > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "reinstall"; }
grep -q "name: edited-cell" /etc/picker/station.yaml || fail "reinstall replaced the edited conffile"
# The same package as the next revision: an upgrade.
dpkg-deb -R "$deb" "$work/next"
version=$(dpkg-deb -f "$deb" Version)
sed -i "s/^Version: .*/Version: ${version}+upgrade1/" "$work/next/DEBIAN/control"
dpkg-deb --root-owner-group -b "$work/next" "$work/next.deb" > /dev/null
apt-get install -y -q "$work/next.deb" > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "upgrade"; }
[ "$(dpkg-query -W -f='${Version}' picker)" = "${version}+upgrade1" ] || fail "upgrade not installed"
grep -q "name: edited-cell" /etc/picker/station.yaml || fail "upgrade replaced the edited conffile"
getent passwd picker > /dev/null || fail "upgrade lost the user"

echo "--- purge"
touch /var/lib/picker/scans/leftover
apt-get purge -y -q picker > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "purge"; }
snapshot > "$work/after"
if ! diff "$work/before" "$work/after" > "$work/diff"; then
  cat "$work/diff"; fail "purge left the file tree changed"
fi
echo "PASS"
