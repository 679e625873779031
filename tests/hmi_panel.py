#!/usr/bin/python3
"""The HMI as a panel builder uses it, checked with pymodbus's ModbusTcpClient (python3-pymodbus
under Debian's python3: a Modbus client the project does not otherwise use; mbpoll and raw
sockets are hmi.sh's and hmi_refuse.py's) against a running controller (accumctl sim
--realtime --socket --hmi, the server accumctl run starts). One case per run:

  export  `params --modbus-map --format csv` parses with python's csv, `--format json` with
          python's json; both list every tag of the text map and no other, with the same
          fields; the map version is the same in the text, the JSON and the CSV (the hash
          docs/operation.md gives, computed here from the CSV) and in input register 21 of a
          running controller; every enumeration's legend lists each of its choices (as the
          parameter parser's refusal names them), every legend's values are 0, 1, 2, ...;
          an unknown --format is refused naming the allowed ones
  ack     a fault injected in the sim (sim.fault=valve for 0.5 s) stays latched after its
          cause is gone; cmd.ack (holding 1000) = 0 or 2 is refused with exception 3 and
          acknowledges nothing, = 1 clears it (input registers 0 and 2: RUN, no fault; the
          event log: ACK, CLEAR valve) and reads back 0
  mode    cmd.mode (holding 1001) = 1 takes the supervisor to STANDBY, = 2 (FC 16) back to
          RUN, each read back; 0, 3 and 65535 are refused with exception 3 and change nothing
  off     with hmi.write off, cmd.ack and cmd.mode are refused with exception 1 (ILLEGAL
          FUNCTION, as a parameter's write is): the latched fault stays, the state stays; the
          same fault then clears with `accumctl ack` over the command socket

Timing: a controller is ready when its command socket answers; a wait for the loop (a state
shown, a fault latched) is asked again until it shows, capped at CAP_S, which only a hung
controller reaches. "Changes nothing" is checked once the loop has run TICKS_PAST cycles past
the refused write (it would take a request at its next tick, and the tags lag the loop by at
most one 10 Hz refresh, 100 cycles). pymodbus's time-out is REPLY_S (10 s), a cap for a hang.
usage: hmi_panel.py ACCUMCTL WORK_DIR CASE"""
import csv
import inspect
import io
import json
import os
import re
import socket
import struct
import subprocess
import sys
import time

import pymodbus
from pymodbus.client import ModbusTcpClient

CAP_S = 60
REPLY_S = 10
TICKS_PAST = 300
FAULT_AT, FAULT_FOR = 1.0, 0.5  # sim.fault_at, sim.fault_for: the valve's fault, s of loop time
ACK, MODE = 1000, 1001
STANDBY, RUN, FAULT = 1, 2, 3
VALVE_BIT = 10  # sup_fault_name(10) is "valve", checked against the map's legend below

accumctl, work, case = sys.argv[1], sys.argv[2], sys.argv[3]
os.makedirs(work, exist_ok=True)
sock_path = os.path.join(work, case + ".sock")
err_path = os.path.join(work, case + "-sim.err")
events_path = os.path.join(work, case + "-events.log")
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


# pymodbus 3.0 (Debian 12) names the unit id `slave`; 2.x named it `unit`, 3.10 `device_id`.
print("pymodbus %s" % pymodbus.__version__)
if int(pymodbus.__version__.split(".")[0]) < 3:
    raise SystemExit("%s: FAIL: pymodbus %s: pymodbus.client.ModbusTcpClient needs 3.0 or later"
                     % (case, pymodbus.__version__))
_params = inspect.signature(ModbusTcpClient.read_input_registers).parameters
UNIT = {next(k for k in ("device_id", "slave", "unit") if k in _params): 1}


def run(*args):
    return subprocess.run([accumctl, *args], capture_output=True, text=True)


def ctl(*args):
    r = run(*args, "--socket", sock_path)
    return r.stdout + r.stderr


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def start(*sets, want="state RUN"):
    """The controller with the HMI on a free port, its status starting with want; its process
    and a connected client."""
    for _ in range(5):
        port = free_port()
        # The event log is appended to: one left by an earlier run would show its ACK here.
        for path in (sock_path, events_path):
            if os.path.exists(path):
                os.unlink(path)
        cmd = [accumctl, "sim", "--realtime", "--scenario", "hold", "--set",
               "sim.hold_time=3600", "--socket", sock_path, "--hmi", "--events", events_path,
               "--set", "hmi.port=%d" % port]
        for s in sets:
            cmd += ["--set", s]
        cmd.append("--quiet")
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(err_path, "w"))
        end = time.monotonic() + CAP_S
        while proc.poll() is None and time.monotonic() < end:
            if os.path.exists(sock_path) and ctl("status").startswith(want):
                c = ModbusTcpClient("127.0.0.1", port=port, timeout=REPLY_S)
                if not c.connect():
                    raise SystemExit("%s: FAIL: pymodbus cannot connect to port %d" %
                                     (case, port))
                return proc, c
            time.sleep(0.05)
        if proc.poll() is None:
            proc.kill()
            print("%s: FAIL: no '%s' within %d s: %s" % (case, want, CAP_S, ctl("status")))
            sys.exit(1)
        if "cannot listen" not in open(err_path).read():
            break
    print("%s: FAIL: the controller did not start:" % case)
    print("    " + open(err_path).read().replace("\n", "\n    "))
    sys.exit(1)


def status(c):
    """(state, faults, ticks) from the input registers."""
    r = c.read_input_registers(0, count=16, **UNIT)
    if r.isError():
        raise SystemExit("%s: FAIL: input registers 0 .. 15: %s" % (case, r))
    w = r.registers
    return w[0], w[2] << 16 | w[3], w[14] << 16 | w[15]


def until(c, what, cond):
    """Reads the status until cond(state, faults) holds, at most CAP_S; whether it did."""
    end = time.monotonic() + CAP_S
    while True:
        st, faults, _ = status(c)
        if cond(st, faults):
            ok()
            return True
        if time.monotonic() > end:
            bad("%s: not within %d s (state %d, faults 0x%x)" % (what, CAP_S, st, faults))
            return False
        time.sleep(0.02)


def after_ticks(c):
    """The status once the loop has run TICKS_PAST cycles past now."""
    _, _, t0 = status(c)
    end = time.monotonic() + CAP_S
    while True:
        st, faults, t = status(c)
        if t >= t0 + TICKS_PAST:
            return st, faults
        if time.monotonic() > end:
            raise SystemExit("%s: FAIL: the loop is not running (ticks %d)" % (case, t))
        time.sleep(0.02)


def exception(r):
    """The exception code of a reply, or 0 for a normal one."""
    return r.exception_code if r.isError() and hasattr(r, "exception_code") else 0


def describe(r):
    return "exception %d" % exception(r) if exception(r) else ("%s" % r)


def refused(r, code, what):
    check(exception(r) == code, "%s: %s, not exception %d" % (what, describe(r), code))


def accepted(r, what):
    check(not r.isError(), "%s: %s" % (what, describe(r)))


def holding(c, addr):
    r = c.read_holding_registers(addr, count=1, **UNIT)
    return None if r.isError() else r.registers[0]


def log():
    return ctl("log", "64")


def fault_latched(c):
    """Waits for the injected fault to be latched and its cause gone (the loop past its end)."""
    until(c, "the valve's fault latched", lambda st, f: st == FAULT and f >> VALVE_BIT & 1)
    end = time.monotonic() + CAP_S
    while True:
        m = re.search(r"^loop time ([0-9.]+) s", ctl("status"), re.M)
        if m and float(m.group(1)) > FAULT_AT + FAULT_FOR + 0.1:
            break
        if time.monotonic() > end:
            raise SystemExit("%s: FAIL: the loop time does not pass %g s" %
                             (case, FAULT_AT + FAULT_FOR))
        time.sleep(0.05)
    st, faults = after_ticks(c)
    check(st == FAULT and faults >> VALVE_BIT & 1,
          "the fault, its cause gone: state %d, faults 0x%x, not FAULT and valve latched" %
          (st, faults))


FAULT_SETS = ("sim.fault=valve", "sim.fault_at=%g" % FAULT_AT, "sim.fault_for=%g" % FAULT_FOR)


def case_ack():
    proc, c = start("hmi.write=on", *FAULT_SETS, want="state")
    fault_latched(c)
    for v in (0, 2, 65535):
        refused(c.write_register(ACK, v, **UNIT), 3, "cmd.ack = %d" % v)
    st, faults = after_ticks(c)
    check(st == FAULT and faults >> VALVE_BIT & 1,
          "a refused cmd.ack acknowledged: state %d, faults 0x%x" % (st, faults))
    check(" ACK" not in log(), "a refused cmd.ack is in the event log:\n" + log())
    accepted(c.write_register(ACK, 1, **UNIT), "cmd.ack = 1")
    until(c, "cmd.ack = 1: the fault cleared, RUN again", lambda st, f: f == 0 and st == RUN)
    check(holding(c, ACK) == 0, "cmd.ack reads %s, not 0" % holding(c, ACK))
    end = time.monotonic() + CAP_S
    while not (" ACK" in log() and "CLEAR valve" in log()) and time.monotonic() < end:
        time.sleep(0.05)
    check(" ACK" in log() and "CLEAR valve" in log(), "no ACK, CLEAR valve in the log:\n" + log())
    c.close()
    proc.terminate()
    proc.wait()


def case_mode():
    proc, c = start("hmi.write=on")
    check(holding(c, MODE) == 0, "cmd.mode reads %s before a request, not 0" % holding(c, MODE))
    accepted(c.write_register(MODE, STANDBY, **UNIT), "cmd.mode = 1 (standby)")
    until(c, "cmd.mode = 1: STANDBY", lambda st, f: st == STANDBY)
    check(holding(c, MODE) == STANDBY, "cmd.mode reads %s, not 1" % holding(c, MODE))
    accepted(c.write_registers(MODE, [RUN], **UNIT), "cmd.mode = 2 (run), FC 16")
    until(c, "cmd.mode = 2: RUN", lambda st, f: st == RUN)
    check(holding(c, MODE) == RUN, "cmd.mode reads %s, not 2" % holding(c, MODE))
    for v in (0, 3, 65535):
        refused(c.write_register(MODE, v, **UNIT), 3, "cmd.mode = %d" % v)
    st, _ = after_ticks(c)
    check(st == RUN, "a refused cmd.mode changed the state: %d, not RUN" % st)
    check(holding(c, MODE) == RUN, "a refused cmd.mode changed what it reads: %s" %
          holding(c, MODE))
    check("MODE standby requested" in log() and "MODE run requested" in log(),
          "the mode requests are not in the log:\n" + log())
    c.close()
    proc.terminate()
    proc.wait()


def case_off():
    proc, c = start(*FAULT_SETS, want="state")
    fault_latched(c)
    for v in (1, 0, 7):
        refused(c.write_register(ACK, v, **UNIT), 1, "cmd.ack = %d with hmi.write off" % v)
    refused(c.write_registers(ACK, [1], **UNIT), 1, "cmd.ack = 1 (FC 16) with hmi.write off")
    refused(c.write_register(MODE, STANDBY, **UNIT), 1, "cmd.mode = 1 with hmi.write off")
    st, faults = after_ticks(c)
    check(st == FAULT and faults >> VALVE_BIT & 1,
          "cmd.ack with hmi.write off acknowledged: state %d, faults 0x%x" % (st, faults))
    check(holding(c, ACK) == 0 and holding(c, MODE) == 0,
          "the refused commands changed what the tags read: %s, %s" %
          (holding(c, ACK), holding(c, MODE)))
    # The fault was one an acknowledgement clears: the refusal is what kept it.
    check(ctl("ack").startswith("ok"), "accumctl ack: " + ctl("ack"))
    if until(c, "accumctl ack: the fault cleared, RUN again", lambda st, f: f == 0 and st == RUN):
        refused(c.write_register(MODE, STANDBY, **UNIT), 1, "cmd.mode = 1 with hmi.write off")
        st, _ = after_ticks(c)
        check(st == RUN, "cmd.mode with hmi.write off changed the state: %d, not RUN" % st)
    with open(err_path) as f:
        err = f.read()
    check("refused: FC 6: writes are off (hmi.write)" in err,
          "no note of the refused write on stderr:\n" + err)
    c.close()
    proc.terminate()
    proc.wait()


def text_map():
    """(bank, address, name) of each tag of the text map, and its version."""
    out = run("params", "--modbus-map").stdout
    tags, bank = [], None
    for line in out.splitlines():
        if line.startswith("input registers"):
            bank = "input"
        elif line.startswith("holding registers") or line.startswith("command tags"):
            bank = "holding"
        f = line.split()
        if bank and len(f) >= 4 and f[0].isdigit():
            tags.append((bank, int(f[0]), f[3]))
    m = re.search(r"^map version (\d+) \(input register 21\)$", out, re.M)
    return tags, int(m.group(1)) if m else None


FIELDS = ["address", "register_type", "name", "data_type", "unit", "scale", "access",
          "description", "legend"]


def version_of(rows):
    """docs/operation.md's map version: FNV-1a (32-bit) over each tag's register type, address,
    name, data type, unit, scale, access and legend, tab-separated, a newline after each, the
    two 16-bit halves XORed."""
    h = 2166136261
    for r in rows:
        line = "\t".join(str(r[k]) for k in ("register_type", "address", "name", "data_type",
                                             "unit", "scale", "access", "legend")) + "\n"
        for b in line.encode():
            h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return (h >> 16) ^ (h & 0xFFFF)


def legend_values(legend):
    """[(value, name)] of a legend "0 a, 1 b, ..."."""
    return [(int(e.split(" ", 1)[0]), e.split(" ", 1)[1]) for e in legend.split(", ")]


def case_export():
    text, text_version = text_map()
    check(len(text) > 100, "the text map has %d tags" % len(text))
    r = run("params", "--modbus-map", "--format", "csv")
    check(r.returncode == 0, "--format csv: exit %d: %s" % (r.returncode, r.stderr))
    reader = csv.DictReader(io.StringIO(r.stdout, newline=""))
    check(reader.fieldnames == FIELDS, "the CSV's header: %s" % reader.fieldnames)
    rows = list(reader)
    r = run("params", "--modbus-map", "--format", "json")
    check(r.returncode == 0, "--format json: exit %d: %s" % (r.returncode, r.stderr))
    doc = json.loads(r.stdout)
    tags = doc["tags"]
    # Every tag of the text map in both, and no other, in the same order.
    key = [(t["register_type"], int(t["address"]), t["name"]) for t in rows]
    check(key == text, "the CSV's tags are not the text map's:\n%s\n%s" % (key, text))
    key = [(t["register_type"], t["address"], t["name"]) for t in tags]
    check(key == text, "the JSON's tags are not the text map's")
    for row, tag in zip(rows, tags):
        check(set(tag) == set(FIELDS), "%s: the JSON's fields %s" % (tag["name"], sorted(tag)))
        same = {k: str(tag[k]) for k in FIELDS} == row
        check(same, "%s: CSV %s, JSON %s" % (row["name"], row, tag))
    names = [t["name"] for t in tags]
    check(len(set(names)) == len(names), "a name twice in the map")
    # The version: the text's, the JSON's, the hash of the CSV's rows.
    v = doc["map_version"]
    check(isinstance(v, int) and 0 <= v < 65536, "map_version %r" % v)
    check(v == text_version, "map version %s in the text, %s in the JSON" % (text_version, v))
    check(v == version_of(rows), "map version %d, the hash of the CSV's rows %d" %
          (v, version_of(rows)))
    mv = [t for t in tags if t["name"] == "map_version"]
    check(mv and mv[0]["register_type"] == "input" and mv[0]["address"] == 21 and
          ("%d for this map" % v) in mv[0]["description"], "the map_version tag: %s" % mv)
    # The legends: values 0, 1, 2, ... each named; an enumeration's are its choices.
    by = {t["name"]: t for t in tags}
    for t in tags:
        if not t["legend"]:
            continue
        vals = legend_values(t["legend"])
        want = list(range(len(vals)))
        check([n for n, _ in vals] == want and all(s.strip() for _, s in vals),
              "%s: legend %r is not 0, 1, 2, ... each named" % (t["name"], t["legend"]))
        if t["register_type"] == "holding" and t["data_type"] == "float32" and \
                t["legend"] != "0 off, 1 on":
            r = run("params", "--set", t["name"] + "=not-a-choice")
            m = re.search(r"is not one of: (.*)$", r.stderr, re.M)
            choices = m.group(1).split(", ") if m else None
            check(choices == [s for _, s in vals], "%s: legend %r, choices %s" %
                  (t["name"], t["legend"], choices))
    for name, part in (("mode", "0 off, 1 pressure, 2 boost, 3 cascade, 4 pressure-only"),
                       ("state", "0 INIT, 1 STANDBY, 2 RUN, 3 FAULT"),
                       ("cmd.mode", "0 none, 1 standby, 2 run"),
                       ("cmd.ack", "0 none, 1 acknowledge")):
        check(by[name]["legend"] == part, "%s: legend %r" % (name, by[name]["legend"]))
    check(legend_values(by["faults"]["legend"])[VALVE_BIT][1] == "valve",
          "fault bit %d is not valve: %s" % (VALVE_BIT, by["faults"]["legend"]))
    for name, addr in (("cmd.ack", ACK), ("cmd.mode", MODE)):
        check(by[name]["register_type"] == "holding" and by[name]["address"] == addr,
              "%s: %s" % (name, by[name]))
    # An unknown format: exit 2 naming the allowed ones.
    r = run("params", "--modbus-map", "--format", "xml")
    check(r.returncode == 2 and "--format xml: not one of text, csv, json" in r.stderr,
          "--format xml: exit %d: %s" % (r.returncode, r.stderr))
    # A running controller's version register, and a mode it shows, are the export's.
    proc, c = start()
    rr = c.read_input_registers(21, count=1, **UNIT)
    check(not rr.isError() and rr.registers[0] == v,
          "input register 21: %s, the JSON's map_version %d" % (describe(rr), v))
    # (the tags are refreshed at 10 Hz: RUN shows there a moment after the socket says it)
    until(c, "RUN in input register 0", lambda st, f: st == RUN)
    rr = c.read_input_registers(0, count=2, **UNIT)
    modes = dict(legend_values(by["mode"]["legend"]))
    check(not rr.isError() and rr.registers[1] in modes,
          "mode %s is not in its legend %s" % (rr.registers if not rr.isError() else rr, modes))
    c.close()
    proc.terminate()
    proc.wait()


cases = {"export": case_export, "ack": case_ack, "mode": case_mode, "off": case_off}
if case not in cases:
    raise SystemExit("hmi_panel: unknown case %s (%s)" % (case, ", ".join(cases)))
cases[case]()
# A sanitizer build's report (./run.sh test runs the hmi tests under ThreadSanitizer) fails the
# test even where the controller ran on.
with open(err_path) as f:
    err = f.read()
check("Sanitizer" not in err and "runtime error:" not in err, "a sanitizer's report:\n" + err)
print("hmi_panel_%s: %d passed, %d failed" % (case, passed, failed))
sys.exit(1 if failed else 0)
