#!/bin/bash
# ArduCopter SITL from a source tree you point to (nothing of it lives in this repository).
#
#   ARDUPILOT_SRC=/path/to/ardupilot sim/ardupilot_sitl.sh build
#   ARDUPILOT_SRC=/path/to/ardupilot sim/ardupilot_sitl.sh run PORT   # sends MAVLink to udp 127.0.0.1:PORT
#
# build: `waf configure --board sitl` + `waf copter` (tested with tag Copter-4.5.7; its submodules
#        modules/waf, modules/mavlink, modules/DroneCAN/* must be present, and a Python with empy==3.3.4,
#        future, pexpect, pymavlink, dronecan, lxml on PATH). WAF_OPTS overrides the configure options.
# run:   UDP only: SERIAL0 is a UDP client to 127.0.0.1:PORT (the default TCP server on 5760 would wait
#        for a client before booting). Working files (eeprom.bin, logs) go to $SITL_DIR (default a temp dir).
#        Then: fo-control fly --connect udpin:127.0.0.1:PORT --flavour ardupilot
set -euo pipefail
cmd=${1:-}
src=${ARDUPILOT_SRC:-}
if [ -z "$src" ] || [ ! -f "$src/waf" ] || [ ! -d "$src/ArduCopter" ]; then
    echo "ARDUPILOT_SRC must point to an ArduPilot source tree (with ./waf and ArduCopter/); got '${src}'" >&2
    exit 2
fi
case "$cmd" in
build)
    cd "$src"
    git rev-parse HEAD >/dev/null 2>&1 || { echo "$src is not a git work tree: waf needs 'git rev-parse' (git init && git add -A && git commit)" >&2; exit 2; }
    ./waf configure --board sitl ${WAF_OPTS:---disable-networking --disable-scripting --no-submodule-update}
    ./waf copter -j"${JOBS:-2}"
    echo "built: $src/build/sitl/bin/arducopter  (export ARDUPILOT_SITL=$src/build/sitl/bin/arducopter)"
    ;;
run)
    port=${2:?usage: sim/ardupilot_sitl.sh run PORT}
    bin=${ARDUPILOT_SITL:-$src/build/sitl/bin/arducopter}
    [ -x "$bin" ] || { echo "no ArduCopter SITL binary at $bin: run 'sim/ardupilot_sitl.sh build' first" >&2; exit 2; }
    dir=${SITL_DIR:-$(mktemp -d -t arducopter-sitl.XXXXXX)}
    cd "$dir"
    echo "ArduCopter SITL in $dir, MAVLink to udp 127.0.0.1:$port"
    exec "$bin" --model + --speedup 1 --defaults "$src/Tools/autotest/default_params/copter.parm" -I0 --wipe \
        --serial0 "udpclient:127.0.0.1:$port"
    ;;
*)
    echo "usage: ARDUPILOT_SRC=/path/to/ardupilot $0 build | run PORT" >&2
    exit 2
    ;;
esac
