#!/usr/bin/env python3
"""Prints the table of crates/fov-core/src/libm_lanes.rs: per m in 0..128 the bits of T_m, the
double nearest 2^(m/128)/H_m - 1, and the bits of H_m, the double nearest 2^(m/128), less m << 45.
Python's decimal at 80 digits; float(Decimal) rounds to nearest."""
from decimal import Decimal, getcontext
import struct

getcontext().prec = 80
LN2 = Decimal(2).ln()


def bits(v: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", v))[0]


def grouped(b: int) -> str:
    return "0x" + "_".join(f"{b:016x}"[i : i + 4] for i in range(0, 16, 4))


for m in range(128):
    exact = (LN2 * m / 128).exp()
    h = float(exact)
    t = float((exact - Decimal(h)) / Decimal(h))
    tail_bits, scale_bits = bits(t), bits(h) - (m << 45)
    print(f"    {grouped(tail_bits)}, {grouped(scale_bits)},")
