#!/usr/bin/env bash
# The command socket among many clients, and the client against a server that does not answer.
#
# Silent clients: 200 connections that send nothing must not delay an operator's `status`. The
# server gives each client CTLSOCK_LINE_S (1 s) from its connection for its whole line, so the
# check is an order, not a duration: `status`, sent after the silent clients connected, is
# answered while silent clients that connected before it are still waiting for their answer
# (a server that takes one client at a time answers every one of them first, 1 s each). If the
# answer itself took longer than the silent clients' second (a machine so loaded that they ran
# out meanwhile), the order proves nothing, and it is tried again (at most 3 times). Past 64
# waiting at once, the one that has waited longest is dropped with an error line naming the
# limit. Then `accumctl status` (the CLI) among 200 silent clients answers, within its own 10 s.
#
# The client: against a server that accepts and never answers, and one whose backlog is full
# (it never accepts), `accumctl status` ends with exit 1 and a message naming the socket and the
# time waited: --timeout 1, and the default 10 s. Each call runs under `timeout 60`, a cap for a
# hang, which is the defect.
# usage: sock_clients.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
CAP_S=60
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
command -v python3 >/dev/null || { echo "sock_clients: FAIL: python3 missing"; exit 1; }
# expect NAME STATUS "FRAGMENT"... -- ARGS...: accumctl ARGS exits STATUS, printing each fragment.
expect() {
    local name=$1 want=$2
    shift 2
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc good=1
    out=$(timeout $CAP_S "$a" "$@" 2>&1 </dev/null)
    rc=$?
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "$name: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | head -20 | sed 's/^/    /'
    fi
}

## many silent clients
sock=$w/c.sock
rm -f "$sock"
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" --quiet \
    >sim.out 2>&1 &
sim=$!
end=$((SECONDS + CAP_S))
until [ -S "$sock" ] && timeout $CAP_S "$a" status --socket "$sock" 2>/dev/null |
    grep -q "^state RUN"; do
    if ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; then
        echo "sock_clients: FAIL: no server answering at $sock"
        cat sim.out
        kill $sim 2>/dev/null
        exit 1
    fi
    sleep 0.05
done
out=$(timeout 300 python3 - "$sock" <<'EOF'
import select, socket, sys, time
path = sys.argv[1]

def silent(n):
    """n connections that send nothing (those the backlog has no room for are not made)."""
    socks = []
    for _ in range(n):
        s = socket.socket(socket.AF_UNIX)
        s.setblocking(False)
        try:
            s.connect(path)
            socks.append(s)
        except BlockingIOError:
            s.close()
    return socks

def answered(s):
    return bool(select.select([s], [], [], 0)[0])

for attempt in range(3):
    crowd = silent(200)
    st = socket.socket(socket.AF_UNIX)
    st.settimeout(60)
    t0 = time.monotonic()
    while True:  # a full backlog refuses (EAGAIN) instead of waiting: asked again, for 60 s
        try:
            st.connect(path)
            break
        except BlockingIOError:
            if time.monotonic() - t0 > 60:
                raise
            time.sleep(0.01)
    st.sendall(b"status\n")
    reply = b""
    while True:
        b = st.recv(65536)
        if not b:
            break
        reply += b
    took = time.monotonic() - t0
    waiting = sum(1 for s in crowd if not answered(s))
    for s in crowd:
        s.close()
    st.close()
    print("attempt %d: %d silent connected, status answered in %.2f s, %d still waiting"
          % (attempt + 1, len(crowd), took, waiting))
    if b"state RUN" in reply and waiting > 0:
        print("sock_silent_clients: ok")
        break
    if took < 1.0:
        print("sock_silent_clients: answered, but after the silent clients:", reply[:200])
        break
    time.sleep(1.5)  # the server's table empties (1 s) before the next try

# 80 at once: past 64, the longest waiting is dropped with the limit named.
crowd = silent(80)
seen = b""
for s in crowd:
    s.setblocking(True)
    s.settimeout(30)
    try:
        seen += s.recv(4096)
    except OSError:
        pass
    s.close()
if b"error: too many clients: 64 waiting at once, the most" in seen:
    print("sock_too_many_clients: ok")
else:
    print("sock_too_many_clients: no client was told; answers:", seen[:300])
EOF
)
echo "$out" | sed 's/^/    /'
grep -q "^sock_silent_clients: ok" <<<"$out" && ok || bad "sock_silent_clients"
grep -q "^sock_too_many_clients: ok" <<<"$out" && ok || bad "sock_too_many_clients"
# The CLI among 200 silent clients, held open for 30 s.
python3 - "$sock" >crowd.out 2>&1 <<'EOF' &
import socket, sys, time
socks = []
for _ in range(200):
    s = socket.socket(socket.AF_UNIX)
    s.setblocking(False)
    try:
        s.connect(sys.argv[1])
        socks.append(s)
    except BlockingIOError:
        s.close()
print("connected", len(socks), flush=True)
time.sleep(30)
EOF
crowd=$!
end=$((SECONDS + CAP_S))
until grep -q connected crowd.out 2>/dev/null || [ $SECONDS -ge $end ]; do sleep 0.05; done
expect sock_silent_clients_cli 0 "state RUN" -- status --socket "$sock"
kill $crowd 2>/dev/null
wait $crowd 2>/dev/null
expect sock_silent_clients_after 0 "state RUN" -- status --socket "$sock"
kill $sim
wait $sim 2>/dev/null

## a server that accepts and never answers; one that never accepts
rm -f mute.sock full.sock
python3 - "$w/mute.sock" "$w/full.sock" >fake.out 2>&1 <<'EOF' &
import socket, sys, time
mute = socket.socket(socket.AF_UNIX)
mute.bind(sys.argv[1])
mute.listen(8)
full = socket.socket(socket.AF_UNIX)
full.bind(sys.argv[2])
full.listen(0)
keep = []
# fill full's backlog: connections it never accepts
for _ in range(4):
    c = socket.socket(socket.AF_UNIX)
    c.setblocking(False)
    try:
        c.connect(sys.argv[2])
        keep.append(c)
    except BlockingIOError:
        c.close()
print("ready", flush=True)
mute.settimeout(1.0)
end = time.monotonic() + 200
while time.monotonic() < end:
    try:
        c, _ = mute.accept()
        keep.append(c)  # accepted, never answered
    except socket.timeout:
        pass
EOF
fake=$!
end=$((SECONDS + CAP_S))
until grep -q ready fake.out 2>/dev/null || [ $SECONDS -ge $end ]; do sleep 0.05; done
expect client_timeout 1 "accumctl: --socket $w/mute.sock: no answer within 1 s" -- \
    status --socket "$w/mute.sock" --timeout 1
expect client_timeout_default 1 "accumctl: --socket $w/mute.sock: no answer within 10 s" -- \
    get pid.kp --socket "$w/mute.sock"
expect client_timeout_no_accept 1 "accumctl: --socket $w/full.sock: the server took no connection within 1 s" \
    -- status --socket "$w/full.sock" --timeout 1
expect client_timeout_bad 2 "--timeout 0: must be a number of seconds in 0 .. 3600" -- \
    status --socket "$w/mute.sock" --timeout 0
kill $fake 2>/dev/null
wait $fake 2>/dev/null

echo "sock_clients: $pass passed, $fails failed"
[ $fails -eq 0 ]
