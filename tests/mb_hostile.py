#!/usr/bin/python3
"""A hostile Modbus TCP server for the backend's tests: it answers every read (FC 3 or 4) with
one configured defect, in raw bytes, so that replies libmodbus would never build can be sent.

usage: mb_hostile.py DEFECT [--requests N] [--seconds S] [--value F]

It listens on 127.0.0.1 on a port the kernel chooses and prints "port P" on its first line
(flushed), so tests beside each other never share a port. It serves one connection at a time,
and a client that reconnects is served again. It exits after answering N requests (200) or after
S seconds (10), whichever comes first, so a test that goes wrong cannot leave it running.

Registers: every register reads 0, except 2-3, the float32 F (53.78, a pressure in bar), high
word first, as a Keller transmitter sends P1.

DEFECT, one per run:
  none        a correct reply
  unit        the unit id of another device (the request's + 1): a gateway's reply for another
  protocol    protocol id 0x0100 (Modbus is 0)
  length      the MBAP length 50 more than the PDU's
  tid         the transaction id of another request (the request's + 1)
  function    the other read's function code (4 for 3, 3 for 4), the PDU otherwise right
  bytecount   a byte count 2 more than asked, with 2 more data bytes (the MBAP length agrees)
  exception:C exception code C (1..255)
  float3e38   a correct reply, with 3e38 in registers 2-3
"""
import select
import socket
import struct
import sys
import time

DEFECTS = ("none", "unit", "protocol", "length", "tid", "function", "bytecount", "float3e38")


def usage(msg):
    sys.stderr.write("mb_hostile.py: %s\n" % msg)
    sys.exit(2)


def parse_args(argv):
    if not argv:
        usage("no DEFECT (one of %s, exception:C)" % ", ".join(DEFECTS))
    defect, exc = argv[0], 0
    if defect.startswith("exception:"):
        try:
            exc = int(defect[10:])
        except ValueError:
            exc = -1
        if not 1 <= exc <= 255:
            usage("%s: the exception code must be 1..255" % defect)
        defect = "exception"
    elif defect not in DEFECTS:
        usage("unknown DEFECT '%s' (one of %s, exception:C)" % (defect, ", ".join(DEFECTS)))
    opts = {"--requests": 200, "--seconds": 10.0, "--value": 53.78}
    rest = argv[1:]
    while rest:
        if rest[0] not in opts or len(rest) < 2:
            usage("unknown option or missing value: %s" % " ".join(rest))
        try:
            opts[rest[0]] = type(opts[rest[0]])(rest[1])
        except ValueError:
            usage("%s %s: not a number" % (rest[0], rest[1]))
        rest = rest[2:]
    if not 1 <= opts["--requests"] <= 100000 or not 0 < opts["--seconds"] <= 600:
        usage("--requests must be 1..100000 and --seconds 0..600")
    return defect, exc, opts


def registers(addr, count, value):
    hi, lo = struct.unpack(">HH", struct.pack(">f", value))
    regs = {2: hi, 3: lo}
    return b"".join(struct.pack(">H", regs.get(a, 0)) for a in range(addr, addr + count))


def reply(defect, exc, value, req):
    """The reply to one request (MBAP header + PDU), with the defect."""
    tid, proto, _length, unit = struct.unpack(">HHHB", req[:7])
    fc = req[7]
    if fc not in (3, 4) or len(req) < 12:
        pdu = bytes([fc | 0x80, 1])  # not a read: ILLEGAL FUNCTION, as a device answers
    elif defect == "exception":
        pdu = bytes([fc | 0x80, exc])
    else:
        addr, count = struct.unpack(">HH", req[8:12])
        data = registers(addr, count, 3e38 if defect == "float3e38" else value)
        if defect == "bytecount":
            data += b"\x00\x00"
        if defect == "function":
            fc = 4 if fc == 3 else 3
        pdu = bytes([fc, len(data)]) + data
    length = len(pdu) + 1 + (50 if defect == "length" else 0)
    if defect == "unit":
        unit = (unit + 1) & 0xFF
    if defect == "protocol":
        proto = 0x0100
    if defect == "tid":
        tid = (tid + 1) & 0xFFFF
    return struct.pack(">HHHB", tid, proto, length, unit) + pdu


def read_request(conn, buf):
    """One whole request from buf and the socket, or None if the client went."""
    while True:
        if len(buf) >= 7:
            need = 6 + struct.unpack(">H", bytes(buf[4:6]))[0]
            if len(buf) >= need:
                req = bytes(buf[:need])
                del buf[:need]
                return req
        r, _, _ = select.select([conn], [], [], 0.05)
        if not r:
            return b""  # nothing yet: the caller checks its time
        chunk = conn.recv(4096)
        if not chunk:
            return None
        buf.extend(chunk)


def main():
    defect, exc, opts = parse_args(sys.argv[1:])
    end = time.monotonic() + opts["--seconds"]
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    print("port %d" % srv.getsockname()[1], flush=True)
    answered = 0
    while answered < opts["--requests"] and time.monotonic() < end:
        r, _, _ = select.select([srv], [], [], 0.05)
        if not r:
            continue
        conn, _ = srv.accept()
        buf = bytearray()
        with conn:
            while answered < opts["--requests"] and time.monotonic() < end:
                try:
                    req = read_request(conn, buf)
                except OSError:
                    break
                if req is None:
                    break
                if not req:
                    continue
                try:
                    conn.sendall(reply(defect, exc, opts["--value"], req))
                except OSError:
                    break
                answered += 1
    srv.close()


if __name__ == "__main__":
    main()
