#!/bin/bash
# ArduCopter SITL from a source tree you point to (nothing of it lives in this repository).
#
#   ARDUPILOT_SRC=/path/to/ardupilot sim/ardupilot_sitl.sh build
#   ARDUPILOT_SRC=/path/to/ardupilot sim/ardupilot_sitl.sh run PORT   # MAVLink to udp 127.0.0.1:PORT
#
# Source tree (tested: tag Copter-4.5.7, commit 2a3dc4b7bf25): the tag's tree plus its submodules at
# the commits it pins (`git ls-tree Copter-4.5.7 modules/`): modules/waf, modules/mavlink (with its
# pymavlink), modules/DroneCAN/{DSDL,dronecan_dsdlc,libcanard,pydronecan}. lwip is not needed
# (--disable-networking). waf calls `git rev-parse`: an extracted tree needs
# `git init && git add -A && git commit` once.
#
# build: `waf configure --board sitl` + `waf copter`, with a Python on PATH that has empy==3.3.4,
#        future, pexpect, pymavlink, dronecan, lxml (a venv of its own is fine:
#        PATH=/path/to/venv/bin:$PATH). Options (environment):
#          WAF_OPTS   configure options (default --disable-networking --disable-scripting
#                     --no-submodule-update)
#          SITL_OPT   e.g. -O1: replace the sitl board's -O3 in Tools/ardupilotwaf/boards.py first
#                     (on 2 busy cores -O3 takes hours; -O1 built Copter-4.5.7 in 16-60 min
#                     depending on the load); the tree then differs from the tag in that line
#          JOBS       waf -j (default 2)
#          NICE       run the compiler at this nice level (e.g. 19 on a shared machine)
#        Make sure no waf worker of an aborted build still writes into build/ before rebuilding.
# run:   UDP only: SERIAL0 is a UDP client to 127.0.0.1:PORT (the default TCP server on 5760 would
#        wait for a client before booting); SERIAL1/SERIAL2 are switched off (their defaults are
#        TCP servers on all interfaces). ArduCopter itself still listens for simulated RC on udp
#        5501 + 10 * INSTANCE. Working files (eeprom.bin, logs) go to $SITL_DIR (default a temp
#        dir); --wipe: parameters start from Tools/autotest/default_params/copter.parm each time.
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
    if [ -n "${SITL_OPT:-}" ]; then
        # the first -O3 of Tools/ardupilotwaf/boards.py is the sitl board's (class sitl)
        python3 - "$SITL_OPT" <<'EOF'
import re, sys
p = 'Tools/ardupilotwaf/boards.py'
s = open(p).read()
a = s.index('class sitl(Board):')
b = s.index('\nclass ', a + 1)
body, n = re.subn(r"'-O[0-9s]'", repr(sys.argv[1]), s[a:b], count=1)
if not n:
    sys.exit(f'{p}: no optimisation flag in class sitl')
open(p, 'w').write(s[:a] + body + s[b:])
print(f'{p}: sitl board optimisation {sys.argv[1]}')
EOF
    fi
    nice=()
    [ -n "${NICE:-}" ] && nice=(nice -n "$NICE")
    "${nice[@]}" ./waf configure --board sitl ${WAF_OPTS:---disable-networking --disable-scripting --no-submodule-update}
    "${nice[@]}" ./waf copter -j"${JOBS:-2}"
    echo "built: $src/build/sitl/bin/arducopter  (export ARDUPILOT_SITL=$src/build/sitl/bin/arducopter)"
    ;;
run)
    port=${2:?usage: sim/ardupilot_sitl.sh run PORT}
    bin=${ARDUPILOT_SITL:-$src/build/sitl/bin/arducopter}
    [ -x "$bin" ] || { echo "no ArduCopter SITL binary at $bin: run 'sim/ardupilot_sitl.sh build' first" >&2; exit 2; }
    dir=${SITL_DIR:-$(mktemp -d -t arducopter-sitl.XXXXXX)}
    cd "$dir"
    echo "ArduCopter SITL in $dir, MAVLink to udp 127.0.0.1:$port"
    exec "$bin" --model + --speedup 1 --defaults "$src/Tools/autotest/default_params/copter.parm" \
        -I"${INSTANCE:-0}" --wipe \
        --serial0 "udpclient:127.0.0.1:$port" --serial1 none: --serial2 none:
    ;;
*)
    echo "usage: ARDUPILOT_SRC=/path/to/ardupilot $0 build | run PORT" >&2
    exit 2
    ;;
esac
