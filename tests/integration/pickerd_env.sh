# Sourced by the shell integration tests, with $dir set: a variant of the shipped station.yaml in
# $dir for pickerd on a free port (scans in $dir, heartbeat watchdog off), and mbpoll helpers
# (-0: 0-based addresses) against it.
port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
web_port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
cp -r "$PICKER_SOURCE_DIR/firmware_cfg/models" "$dir/"
sed -e "s/  port: 1502/  port: $port/" -e "s/  port: 8080/  port: $web_port/" -e "s|/var/tmp/picker/scans|$dir/scans|" \
    -e "s/  heartbeat_timeout_ms: 1000/  heartbeat_timeout_ms: 0/" \
    "$PICKER_SOURCE_DIR/firmware_cfg/station.yaml" > "$dir/station.yaml"
mb() { mbpoll -m tcp -a 1 -p "$port" -0 -1 "$@" 127.0.0.1; }
# Writes: the values follow the host.
mbw() { local ref=$1; shift; mbpoll -m tcp -a 1 -p "$port" -0 -1 -t 4 -r "$ref" 127.0.0.1 "$@"; }
# The value lines look like "[0]: 	2".
ir() { mb -t 3 -r "$1" -c 1 | sed -n 's/^\[[0-9]*\]:[[:space:]]*//p'; }
