"""Drives tscal's virtual Zaber rotary table with Zaber's own library (zaber-motion): the
devices are detected by broadcast, every axis powers up unreferenced (warning flag WR) and is
homed, then moved and read back in native units, and the reply of every command decodes.

    python drive_table.py /dev/pts/N   (started by run.sh)

The virtual devices are not catalogue products: they are detected without the device
database (identify_devices=False), so positions stay in native units.
"""
import sys

from zaber_motion.ascii import Connection


def main():
    path = sys.argv[1]
    with Connection.open_serial_port(path, baud_rate=115200) as connection:
        devices = connection.detect_devices(identify_devices=False)
        addresses = [d.device_address for d in devices]
        print(f"detected devices {addresses}")
        if addresses != [1, 2]:
            sys.exit(f"expected devices 1 and 2, found {addresses}")
        for device, axis_number, target in [(1, 1, 12000), (1, 2, -8000), (2, 1, 4000)]:
            axis = connection.get_device(device).get_axis(axis_number)
            flags = axis.warnings.get_flags()
            print(f"device {device} axis {axis_number}: flags at start {sorted(flags)}")
            if "WR" not in flags:
                sys.exit("a virtual axis powers up unreferenced (WR)")
            axis.home()
            if not axis.is_homed():
                sys.exit(f"device {device} axis {axis_number} is not homed after `home`")
            axis.move_absolute(target)
            position = axis.get_position()
            print(f"  homed, moved to {target}, reads {position:.0f}")
            if abs(position - target) > 1:
                sys.exit(f"position {position} instead of {target}")
    print("table: zaber-motion detects, homes, moves and reads every axis")


if __name__ == "__main__":
    main()
