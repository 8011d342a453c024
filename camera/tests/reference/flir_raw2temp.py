#!/usr/bin/env python3
"""Independent FLIR raw-to-temperature reference for the camera tests.

Reads the tag values of an exiftool dump (`exiftool FILE > dump.txt`, UTF-8 or
UTF-16) and prints, for each raw value given on the command line, the object
temperature in deg C from the published raw2temp model (Tattersall,
Thermimage; the same formulas as Flirpy and exiftool's FLIR forum thread):
emissivity, reflected, atmospheric (two-term humidity model over half the
distance on each side of the window) and IR-window terms. Plain Python, no
third-party modules, written apart from the Rust code it checks.

usage: flir_raw2temp.py DUMP.txt RAW [RAW ...]
"""
import math
import re
import sys


def read_dump(path):
    data = open(path, "rb").read()
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        text = data.decode("utf-16")
    else:
        text = data.decode("utf-8", "replace")
    tags = {}
    for line in text.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            tags.setdefault(k.strip(), v.strip())
    return tags


def num(tags, key):
    m = re.match(r"[-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?", tags[key])
    return float(m.group(0))


def raw2temp(raw, t):
    E = num(t, "Emissivity")
    OD = num(t, "Object Distance")
    RTemp = num(t, "Reflected Apparent Temperature")
    ATemp = num(t, "Atmospheric Temperature")
    IRWTemp = num(t, "IR Window Temperature")
    IRT = num(t, "IR Window Transmission")
    RH = num(t, "Relative Humidity")  # percent in the dump
    PR1, PB, PF = num(t, "Planck R1"), num(t, "Planck B"), num(t, "Planck F")
    PO, PR2 = num(t, "Planck O"), num(t, "Planck R2")
    ATA1, ATA2 = num(t, "Atmospheric Trans Alpha 1"), num(t, "Atmospheric Trans Alpha 2")
    ATB1, ATB2 = num(t, "Atmospheric Trans Beta 1"), num(t, "Atmospheric Trans Beta 2")
    ATX = num(t, "Atmospheric Trans X")

    emiss_wind = 1 - IRT
    refl_wind = 0
    h2o = (RH / 100) * math.exp(1.5587 + 0.06939 * ATemp - 0.00027816 * ATemp ** 2
                                + 0.00000068455 * ATemp ** 3)
    def tau(d):
        return (ATX * math.exp(-math.sqrt(d) * (ATA1 + ATB1 * math.sqrt(h2o)))
                + (1 - ATX) * math.exp(-math.sqrt(d) * (ATA2 + ATB2 * math.sqrt(h2o))))
    tau1 = tau(OD / 2)
    tau2 = tau(OD / 2)

    def planck(tc):
        return PR1 / (PR2 * (math.exp(PB / (tc + 273.15)) - PF)) - PO

    raw_refl1_attn = (1 - E) / E * planck(RTemp)
    raw_atm1_attn = (1 - tau1) / E / tau1 * planck(ATemp)
    raw_wind_attn = emiss_wind / E / tau1 / IRT * planck(IRWTemp)
    raw_refl2_attn = refl_wind / E / tau1 / IRT * planck(RTemp)
    raw_atm2_attn = (1 - tau2) / E / tau1 / IRT / tau2 * planck(ATemp)
    raw_obj = (raw / E / tau1 / IRT / tau2 - raw_atm1_attn - raw_atm2_attn
               - raw_wind_attn - raw_refl1_attn - raw_refl2_attn)
    return PB / math.log(PR1 / (PR2 * (raw_obj + PO)) + PF) - 273.15


if __name__ == "__main__":
    tags = read_dump(sys.argv[1])
    for r in sys.argv[2:]:
        print("%.6f" % raw2temp(float(r), tags))
