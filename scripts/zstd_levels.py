"""
zstd level against time and ratio on the chunks of a real bag (what ZSTD_LEVEL is chosen by).

Reads the chunks of an MCAP file (a batch bag: ``rins simulate --hours 24 --out DIR``),
decompresses them and compresses them again at each level, best of five, and prints the
time per MiB and the ratio (a 100 Hz default bag holds about 22 bytes per IMU sample).

Usage::

    .venv/bin/python scripts/zstd_levels.py DIR/bag/bag_0.mcap
"""

import struct
import sys
import time

from rins_bringup import mcap

try:  # the standard library's from Python 3.14 on
    from compression import zstd  # type: ignore[import-not-found]
except ImportError:
    from backports import zstd


def chunk_bodies(path: str) -> list[bytes]:
    """The decompressed records of every chunk of an MCAP file."""
    with open(path, 'rb') as stream:
        data = stream.read()
    pos = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    bodies = []
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == mcap.OP_DATA_END:
            break
        if opcode == mcap.OP_CHUNK:
            body = data[pos + 9:pos + 9 + length]
            name_length = struct.unpack_from('<I', body, 28)[0]
            size = struct.unpack_from('<Q', body, 32 + name_length)[0]
            payload = body[40 + name_length:40 + name_length + size]
            bodies.append(zstd.decompress(payload) if name_length else payload)
        pos += 9 + length
    return bodies


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    bodies = chunk_bodies(argv[0])[1:41]  # the first chunk holds the schemas and the URDF
    total = sum(map(len, bodies))
    print(f'{len(bodies)} chunks, {total / 2**20:.1f} MiB of records')
    for level in (-5, -3, -1, 1, 2, 3, 5):
        best = float('inf')
        for _ in range(5):
            t0 = time.perf_counter()
            size = sum(len(zstd.compress(body, level=level)) for body in bodies)
            best = min(best, time.perf_counter() - t0)
        print(f'level {level:3d}: {best / total * 2**20 * 1e3:6.2f} ms/MiB, '
              f'ratio {total / size:5.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
