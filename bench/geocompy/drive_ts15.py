"""Drives tscal's virtual TS15 with GeoComPy, an independent GeoCOM client, and checks that
every reply it gets decodes: each call below must come back with a parsed response, and the
codes the virtual station is meant to send must arrive as GeoComPy reads them.

    python drive_ts15.py /dev/pts/N QUIRKS...   (started by run.sh, which passes the quirks)

Prints one line per call and exits non-zero on the first reply GeoComPy cannot decode or
that is not what the manual's grammar says.
"""
import math
import sys

from geocompy.communication import open_serial
from geocompy.geo import GeoCom
from geocompy.geo.gctypes import GeoComCode


def check(name, response, expect=GeoComCode.OK, show=True):
    code = response.error
    if show:
        print(f"{name:28s} {code.name:17s} <- {response.response}")
    if code is GeoComCode.COM_CANT_DECODE:
        sys.exit(f"GeoComPy could not decode the reply to {name}: {response.response!r}")
    if code is not expect:
        sys.exit(f"{name}: expected {expect.name}, got {code.name} ({response.response!r})")
    return response.params


def main():
    path, quirks = sys.argv[1], set(sys.argv[2:])
    with open_serial(path, speed=19200, timeout=5) as line:
        tps = GeoCom(line)
        check("CSV_GetInstrumentName", tps.csv.get_instrument_name())
        check("CSV_GetInstrumentNo", tps.csv.get_serial_number())
        check("COM_GetSWVersion", tps.com.get_geocom_version())
        # An RPC the virtual station does not have: RC_COM 0, RC GRC_COM_PROC_UNAVAIL.
        check("COM_GetDoublePrecision", tps.com.get_double_precision(),
              GeoComCode.COM_PROC_UNAVAIL)
        face = check("TMC_GetFace", tps.tmc.get_face())
        expected_face = "F2" if "--face-two" in quirks else "F1"
        if face.name != expected_face:
            sys.exit(f"TMC_GetFace: expected {expected_face}, got {face.name}")
        check("AUS_SetUserAtrState", tps.aus.switch_user_atr(True))
        check("AUS_SetUserLockState", tps.aus.switch_user_lock(True))
        check("AUT_FineAdjust", tps.aut.fine_adjust(0.02, 0.02))
        check("AUT_LockIn", tps.aut.lock_in())
        check("MOT_ReadLockStatus", tps.mot.get_lockon_status())
        check("AUT_ChangeFace", tps.aut.change_face("NORMAL", "TARGET"))
        check("TMC_GetFace (after the turn)", tps.tmc.get_face())
        repeats = 0
        for sight in range(20):
            for name, call in [
                ("TMC_GetAngle5", lambda: tps.tmc.get_angle()),
                ("TMC_GetAngle1", lambda: tps.tmc.get_angle_inclination()),
                ("TMC_GetSimpleMea", lambda: tps.tmc.get_simple_measurement()),
                ("TMC_GetFullMeas", lambda: tps.tmc.get_complete_measurement()),
            ]:
                response = call()
                if response.error in (GeoComCode.TMC_BUSY, GeoComCode.TMC_DIST_ERROR):
                    repeats += 1
                    continue
                params = check(name, response, show=sight == 0)
                if params is None:
                    sys.exit(f"{name}: no values in {response.response!r}")
        if "--repeat-rate" in quirks and repeats == 0:
            sys.exit("the station was to answer repeat codes, and none came")
        print(f"repeat codes seen: {repeats}")
        hz, v = (float(a) for a in tps.tmc.get_angle().params)
        print(f"last Hz {math.degrees(hz):.6f} deg, V {math.degrees(v):.6f} deg")
    print("every reply decoded")


if __name__ == "__main__":
    main()
