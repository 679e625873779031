#!/usr/bin/python3
"""A Modbus TCP slave from python3-pymodbus (a peer not written in this project), for the
backend's interoperability test. Holding and input registers carry known values:
  address 2-3   float32 1.5, high word first (ABCD)
  address 10-11 int32 -123456, low word first (CDAB)
  address 20    int16 -42
usage: pymodbus_slave.py PORT"""
import struct
import sys

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartTcpServer


def words_abcd(b):
    return [(b[0] << 8) | b[1], (b[2] << 8) | b[3]]


def main():
    port = int(sys.argv[1])
    regs = [0] * 64
    regs[2:4] = words_abcd(struct.pack(">f", 1.5))
    hi, lo = words_abcd(struct.pack(">i", -123456))
    regs[10:12] = [lo, hi]
    regs[20] = (-42) & 0xFFFF
    block = ModbusSequentialDataBlock(0, regs)
    slave = ModbusSlaveContext(hr=block, ir=ModbusSequentialDataBlock(0, list(regs)),
                               zero_mode=True)
    StartTcpServer(context=ModbusServerContext(slaves=slave, single=True),
                   address=("127.0.0.1", port))


if __name__ == "__main__":
    main()
