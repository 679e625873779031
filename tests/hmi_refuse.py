#!/usr/bin/python3
"""The HMI server's refusals, on a running controller (accumctl sim --realtime --socket --hmi,
the same server accumctl run starts), spoken to over raw Modbus TCP (the ADUs built here, so the
test sees exactly which exception comes back). One case per run:

  enum     an enumeration tag takes only an exact index of its choices: NaN, inf, 2^32, -1, 1.5
           and one past the last answer exception 3 and change nothing (strategy,
           sup.on_load_cell)
  bool     a boolean tag takes only 0 or 1: NaN, inf, -1, 7.5, 2 and 0.5 answer exception 3
           and change nothing (comp.friction)
  number   a whole-number tag takes only a whole number in its range (rt.overrun_count: 7.5,
           NaN, inf, 2^32); a real one only a finite number in its range, and its range's end
           as the float32 the panel writes (pid.kp at 0.1, its maximum)
  clients  8 panels connected at once, idle, and one with half a request: each is answered; at
           hmi.max_clients the next connection is closed at once and a free slot is used again
  idle     a connection that sends nothing for hmi.idle_timeout is closed; one that polls is not
  map      a read or write touching an address outside the map answers exception 2 (input
           registers 0 .. 21, holding 0 .. 2 x live parameters - 1 and the command tags
           1000 .. 1001); the whole map reads

Timing: the controller is ready when its command socket answers "state RUN"; a wait for the
loop (a set taken, a connection closed) is asked again until it shows, capped at CAP_S, which
only a hung controller reaches. Each Modbus answer is waited for at most REPLY_S (10 s): a cap
for a server that never answers (the defect of one client locking out the others), not a
bound on its speed; an answer takes milliseconds.
usage: hmi_refuse.py ACCUMCTL WORK_DIR CASE"""
import math
import os
import socket
import struct
import subprocess
import sys
import time

CAP_S = 60
REPLY_S = 10

accumctl, work, case = sys.argv[1], sys.argv[2], sys.argv[3]
os.makedirs(work, exist_ok=True)
sock_path = os.path.join(work, case + ".sock")
err_path = os.path.join(work, case + "-sim.err")
passed = 0
failed = 0


def ok():
    global passed
    passed += 1


def bad(msg):
    global failed
    failed += 1
    print("FAIL: " + msg, flush=True)


def check(cond, msg):
    ok() if cond else bad(msg)


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def ctl(*args):
    r = subprocess.run([accumctl, *args, "--socket", sock_path], capture_output=True, text=True)
    return r.stdout + r.stderr


def start(*sets):
    """The controller with the HMI on a free port, answering "state RUN"; its port."""
    for _ in range(5):
        port = free_port()
        if os.path.exists(sock_path):
            os.unlink(sock_path)
        cmd = [accumctl, "sim", "--realtime", "--scenario", "hold", "--set",
               "sim.hold_time=3600", "--socket", sock_path, "--hmi", "--events",
               os.path.join(work, case + "-events.log"), "--set", "hmi.port=%d" % port]
        for s in sets:
            cmd += ["--set", s]
        cmd.append("--quiet")
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(err_path, "w"))
        end = time.monotonic() + CAP_S
        while proc.poll() is None and time.monotonic() < end:
            if os.path.exists(sock_path) and ctl("status").startswith("state RUN"):
                return proc, port
            time.sleep(0.05)
        if proc.poll() is None:
            proc.kill()
            print("%s: FAIL: no server within %d s" % (case, CAP_S))
            sys.exit(1)
        if "cannot listen" not in open(err_path).read():
            break
    print("%s: FAIL: the controller did not start:" % case)
    print("    " + open(err_path).read().replace("\n", "\n    "))
    sys.exit(1)


class Client:
    def __init__(self, port):
        self.s = socket.create_connection(("127.0.0.1", port), timeout=REPLY_S)
        self.tid = 0

    def send_pdu(self, pdu):
        self.tid = (self.tid + 1) & 0xFFFF
        self.s.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, 1) + pdu)

    def recv_exact(self, n):
        b = b""
        while len(b) < n:
            c = self.s.recv(n - len(b))
            if not c:
                raise ConnectionError("the server closed the connection")
            b += c
        return b

    def reply(self):
        """(fc, body) of the reply; fc has bit 7 set for an exception, body its code."""
        h = self.recv_exact(7)
        tid, proto, length, _unit = struct.unpack(">HHHB", h)
        if tid != self.tid or proto != 0 or length < 2:
            raise ValueError("bad reply header %r" % h)
        pdu = self.recv_exact(length - 1)
        return pdu[0], pdu[1:]

    def ask(self, pdu):
        self.send_pdu(pdu)
        return self.reply()

    def read(self, fc, addr, count):
        return self.ask(struct.pack(">BHH", fc, addr, count))

    def write_f32(self, addr, value):
        return self.ask(struct.pack(">BHHBf", 16, addr, 2, 4, value))

    def write_bits(self, addr, bits):
        """A float32 tag written as its raw 32 bits (NaN, or any pattern)."""
        return self.ask(struct.pack(">BHHBI", 16, addr, 2, 4, bits))

    def close(self):
        self.s.close()


def describe(r):
    fc, body = r
    if fc & 0x80:
        return "exception %d" % body[0]
    return "accepted (FC %d)" % fc


def is_exception(r, code):
    return r[0] & 0x80 and r[1][:1] == bytes([code])


def tag_address(name):
    out = subprocess.run([accumctl, "params", "--modbus-map"], capture_output=True,
                         text=True).stdout
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 4 and f[3] == name:
            return int(f[0])
    raise SystemExit("%s: FAIL: %s not in the map" % (case, name))


def holding_count():
    out = subprocess.run([accumctl, "params", "--modbus-map"], capture_output=True,
                         text=True).stdout
    hold = out[out.index("holding registers"):out.index("command tags")]
    addrs = [int(l.split()[0]) for l in hold.splitlines() if l.split() and l.split()[0].isdigit()]
    return max(addrs) + 2


def get(name):
    return ctl("get", name).splitlines()[0].strip()  # "NAME = VALUE"


NAN = 0x7FC00000  # a quiet NaN's bits
BAD_INDEX = [("NaN", NAN), ("inf", 0x7F800000), ("-inf", 0xFF800000),
             ("2^32", struct.unpack(">I", struct.pack(">f", 2.0**32))[0])]


def f32_bits(v):
    return struct.unpack(">I", struct.pack(">f", v))[0]


def refused_unchanged(c, name, addr, label, bits, shown_before):
    """A bad write answers exception 3 and leaves the parameter as shown_before (set again over
    the command socket first, so that each write is seen on its own)."""
    out = ctl("set", name, shown_before.split(" = ", 1)[1])
    if not out.startswith("ok "):
        bad("%s: set over the command socket: %s" % (name, out))
    r = c.write_bits(addr, bits)
    check(is_exception(r, 3), "%s = %s: %s, not exception 3 (illegal data value)" %
          (name, label, describe(r)))
    now = get(name)
    check(now == shown_before, "%s = %s changed it: %s, was %s" % (name, label, now,
                                                                      shown_before))


def set_ok(c, name, addr, value, want):
    r = c.write_f32(addr, value)
    check(not r[0] & 0x80, "%s = %g: %s" % (name, value, describe(r)))
    now = get(name)
    check(want in now, "%s = %g: get says '%s', not %s" % (name, value, now, want))
    return now


def case_enum():
    proc, port = start("hmi.write=on")
    c = Client(port)
    # strategy is full (2); sup.on_load_cell is set to ramp (1) first: a bad write that became
    # index 0 (paper, degrade) shows.
    for name, good, want, count in (("strategy", 2, "full", 3), ("sup.on_load_cell", 1, "ramp", 3)):
        a = tag_address(name)
        before = set_ok(c, name, a, good, want)
        cases = BAD_INDEX + [("-1", f32_bits(-1.0)), ("1.5", f32_bits(1.5)),
                             ("%d (one past the last)" % count, f32_bits(count))]
        for label, bits in cases:
            refused_unchanged(c, name, a, label, bits, before)
    c.close()
    with open(err_path) as f:
        err = f.read()
    check("strategy: nan is not one of its choices (0 paper, 1 pid, 2 full)" in err,
          "no note naming the value and the choices on stderr:\n" + err)
    proc.terminate()
    proc.wait()


def case_bool():
    proc, port = start("hmi.write=on")
    c = Client(port)
    name = "comp.friction"
    a = tag_address(name)
    before = set_ok(c, name, a, 0, "off")  # on by default: a bad write that became on shows
    for label, bits in [("NaN", NAN), ("inf", 0x7F800000), ("-inf", 0xFF800000),
                        ("-1", f32_bits(-1.0)), ("7.5", f32_bits(7.5)), ("2", f32_bits(2.0)),
                        ("0.5", f32_bits(0.5))]:
        refused_unchanged(c, name, a, label, bits, before)
    set_ok(c, name, a, 1, "on")
    set_ok(c, name, a, 0, "off")
    c.close()
    proc.terminate()
    proc.wait()


def case_number():
    proc, port = start("hmi.write=on")
    c = Client(port)
    name = "rt.overrun_count"
    a = tag_address(name)
    before = set_ok(c, name, a, 7, "7")
    for label, bits in [("7.5", f32_bits(7.5)), ("NaN", NAN), ("inf", 0x7F800000),
                        ("2^32", f32_bits(2.0**32)), ("-1", f32_bits(-1.0)),
                        ("100001", f32_bits(100001.0))]:
        refused_unchanged(c, name, a, label, bits, before)
    name = "pid.kp"
    a = tag_address(name)
    before = set_ok(c, name, a, 0.003, "0.003 1/psi")
    for label, bits in [("NaN", NAN), ("inf", 0x7F800000), ("-1", f32_bits(-1.0)),
                        ("0.2 (above 0.1)", f32_bits(0.2))]:
        refused_unchanged(c, name, a, label, bits, before)
    set_ok(c, name, a, 0.1, "0.1 1/psi")  # the range's end, as a float32 (0.100000001...)
    c.close()
    proc.terminate()
    proc.wait()


def case_clients():
    proc, port = start()
    # 8 panels, connected one by one and then idle: each time, every panel connected so far is
    # answered while the others hold their connections. Then one sends half a request and
    # stops, and each panel is answered again.
    panels = []
    half = None
    for rounds in range(9):
        if rounds < 8:
            try:
                panels.append(Client(port))
            except OSError as e:
                bad("panel %d of 8: cannot connect while the others are connected (%s)" %
                    (rounds + 1, e))
                proc.kill()
                proc.wait()
                return
        else:
            half = socket.create_connection(("127.0.0.1", port), timeout=REPLY_S)
            half.sendall(struct.pack(">HHHB", 1, 0, 6, 1) + b"\x04")  # the header, the function
        for i, c in enumerate(panels):
            try:
                r = c.read(4, 0, 1)
                check(r[0] == 4 and r[1][0] == 2, "panel %d: %s" % (i + 1, describe(r)))
            except (OSError, ValueError) as e:
                bad("panel %d of %d: no answer while the others are connected (%s)" %
                    (i + 1, len(panels), e))
                proc.kill()
                proc.wait()
                return
    half.sendall(struct.pack(">HH", 0, 1))  # the rest: the request is whole now
    try:
        h = half.recv(64)
        check(len(h) == 11 and h[7] == 4, "the half request, completed: %r" % h)
    except OSError as e:
        bad("the half request, completed: no answer (%s)" % e)
    # Up to hmi.max_clients (16): the 9 held here and 7 more are served, the next is closed.
    more = [Client(port) for _ in range(7)]
    for i, c in enumerate(more):
        try:
            check(c.read(4, 0, 1)[0] == 4, "client %d of 16: not answered" % (10 + i))
        except (OSError, ValueError) as e:
            bad("client %d of 16: no answer (%s)" % (10 + i, e))
    extra = Client(port)
    try:
        r = extra.read(4, 0, 1)
        bad("client 17 of 16: answered %s, not closed" % describe(r))
    except (ConnectionError, ConnectionResetError):
        ok()
    except OSError as e:
        bad("client 17 of 16: not closed at once (%s)" % e)
    extra.close()
    with open(err_path) as f:
        err = f.read()
    check("16 connected, the most (hmi.max_clients)" in err,
          "no note of the refused connection on stderr:\n" + err)
    # A slot given back is used again.
    panels[0].close()
    end = time.monotonic() + CAP_S
    while True:
        c = Client(port)
        try:
            r = c.read(4, 0, 1)
            check(r[0] == 4, "a client in a freed slot: %s" % describe(r))
            break
        except (ConnectionError, ConnectionResetError):
            if time.monotonic() > end:  # the close not seen yet: ask again
                bad("a freed slot is not used again within %d s" % CAP_S)
                break
            time.sleep(0.05)
        finally:
            c.close()
    for c in panels[1:] + more:
        c.close()
    half.close()
    proc.terminate()
    proc.wait()


def case_idle():
    proc, port = start("hmi.idle_timeout=2")
    idle = Client(port)
    busy = Client(port)
    t0 = time.monotonic()
    # The busy one asks every 0.1 s (20 times within the timeout) for 6 s: kept open.
    while time.monotonic() - t0 < 6:
        try:
            busy.read(4, 0, 1)
        except (OSError, ValueError) as e:
            bad("a client asking every 0.1 s was closed (%s)" % e)
            break
        time.sleep(0.1)
    else:
        ok()
    idle.s.settimeout(CAP_S)
    try:
        check(idle.s.recv(1) == b"", "the idle connection got data")
    except OSError as e:
        bad("the idle connection is still open after %d s (%s)" % (CAP_S, e))
    with open(err_path) as f:
        err = f.read()
    check("no whole request in 2 s (hmi.idle_timeout): closed" in err,
          "no note of the idle connection's close on stderr:\n" + err)
    idle.close()
    busy.close()
    proc.terminate()
    proc.wait()


def case_map():
    proc, port = start("hmi.write=on")
    c = Client(port)
    n_hr = holding_count()
    # The whole map reads.
    r = c.read(4, 0, 22)
    check(r[0] == 4 and r[1][0] == 44, "input registers 0 .. 21: %s" % describe(r))
    r = c.read(3, 1000, 2)
    check(r[0] == 3 and r[1][0] == 4, "holding registers 1000 .. 1001: %s" % describe(r))
    r = c.read(3, 0, 100)
    check(r[0] == 3 and r[1][0] == 200, "holding registers 0 .. 99: %s" % describe(r))
    r = c.read(3, 100, n_hr - 100)
    check(r[0] == 3 and r[1][0] == 2 * (n_hr - 100),
          "holding registers 100 .. %d: %s" % (n_hr - 1, describe(r)))
    # Outside it: exception 2.
    for fc, addr, count, what in [(4, 22, 1, "input register 22"),
                                  (4, 21, 2, "input registers 21 .. 22"),
                                  (4, 200, 10, "input registers 200 .. 209"),
                                  (4, 65535, 1, "input register 65535"),
                                  (3, n_hr, 2, "holding registers %d .. %d" % (n_hr, n_hr + 1)),
                                  (3, n_hr - 2, 4, "holding registers %d .. %d" % (n_hr - 2,
                                                                                   n_hr + 1)),
                                  (3, 255, 1, "holding register 255"),
                                  (3, 999, 2, "holding registers 999 .. 1000"),
                                  (3, 1001, 2, "holding registers 1001 .. 1002"),
                                  (3, 1002, 1, "holding register 1002"),
                                  (3, 65530, 6, "holding registers 65530 .. 65535")]:
        r = c.read(fc, addr, count)
        check(is_exception(r, 2), "FC %d of %s: %s, not exception 2 (illegal data address)" %
              (fc, what, describe(r)))
    for addr in (n_hr, n_hr + 2, 300, 999, 1000, 1001):  # 1000, 1001: one register each
        r = c.write_f32(addr, 1.0)
        check(is_exception(r, 2), "a write at holding register %d: %s, not exception 2" %
              (addr, describe(r)))
    # A write across a tag's end, and one not at its start.
    r = c.ask(struct.pack(">BHHBff", 16, 0, 4, 8, 2.0, 1000.0))
    check(is_exception(r, 2), "a write of two tags at once: %s, not exception 2" % describe(r))
    r = c.write_f32(3, 1000.0)
    check(is_exception(r, 2), "a write at an odd address: %s, not exception 2" % describe(r))
    c.close()
    proc.terminate()
    proc.wait()


cases = {"enum": case_enum, "bool": case_bool, "number": case_number, "clients": case_clients,
         "idle": case_idle, "map": case_map}
if case not in cases:
    raise SystemExit("hmi_refuse: unknown case %s (%s)" % (case, ", ".join(cases)))
cases[case]()
# A sanitizer build's report (the HMI is a thread of its own: ./run.sh test runs these under
# ThreadSanitizer) fails the test even where the controller ran on.
with open(err_path) as f:
    err = f.read()
check("Sanitizer" not in err and "runtime error:" not in err, "a sanitizer's report:\n" + err)
print("hmi_%s: %d passed, %d failed" % (case, passed, failed))
sys.exit(1 if failed else 0)
