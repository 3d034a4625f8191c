"""Reads tscal's virtual Modbus RTU inclinometer with two independent Modbus clients, pymodbus
and minimalmodbus, at 19200 baud, and checks that both decode the same η, μ and status: int32
µdeg, high word first, in holding registers 0–3, status in 4. The line is a pseudo-terminal,
which carries no parity bit (pyserial's request for even parity fails on it with EINVAL): the
clients use 8N1 here; on the instrument's real 8E1 line they would pass parity "E".

    python drive_inclinometer.py /dev/pts/N   (started by run.sh)
"""
import sys

import minimalmodbus
import serial
from pymodbus.client import ModbusSerialClient


def int32(high, low):
    value = (high << 16) | low
    return value - (1 << 32) if value >= 1 << 31 else value


def main():
    path = sys.argv[1]
    client = ModbusSerialClient(path, baudrate=19200, bytesize=8, parity="N", stopbits=1,
                                timeout=2, retries=1)
    if not client.connect():
        sys.exit(f"pymodbus cannot open {path}")
    reply = client.read_holding_registers(0, count=5, device_id=1)
    client.close()
    if reply.isError():
        sys.exit(f"pymodbus: {reply}")
    words = reply.registers
    eta, mu, status = int32(words[0], words[1]) * 1e-6, int32(words[2], words[3]) * 1e-6, words[4]
    print(f"pymodbus       η {eta:+.6f}°  μ {mu:+.6f}°  status {status}  <- {words}")

    instrument = minimalmodbus.Instrument(path, 1)
    instrument.serial.baudrate = 19200
    instrument.serial.parity = serial.PARITY_NONE
    instrument.serial.timeout = 2
    words2 = instrument.read_registers(0, 5, functioncode=3)
    print(f"minimalmodbus  registers {words2}")
    # The noise-free bench stands still: both clients read the same words.
    if words2 != words:
        sys.exit(f"the clients disagree: {words} vs {words2}")
    if not (abs(eta) < 15 and abs(mu) < 15 and status == 0):
        sys.exit(f"implausible reading: η {eta}, μ {mu}, status {status}")
    print("inclinometer: both clients decode every reply")


if __name__ == "__main__":
    main()
