#!/usr/bin/env python3
"""Writes small seed corpora for the fuzz targets into fuzz/corpus/<target>/.

Corpora are not committed (see .gitignore); run this before `cargo +nightly fuzz run`.
Small third-party meshes are added too when the shared mesh folder is found
(TGRASP_SHARED_MESHES, or ../../shared/meshes beside the repository).
"""

import os
import pathlib
import struct

HERE = pathlib.Path(__file__).resolve().parent
TRI = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.5)]

SEEDS = {
    "off": {
        "cube.off": b"OFF\n8 6 12\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
        b"4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n",
        "fused.off": b"OFF3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "same_line.off": b"# c\nOFF 3 1 0 # counts\n0 0 0\n1 0 0\n0 1 0\n\n3 0 1 2 255 0 0\n",
        "coff.off": b"COFF\n3 1 0\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n3 0 1 2\n",
    },
    "obj": {
        "quad.obj": b"mtllib a.mtl\no q\nv 0 0 0\nv 1 0 0\nv 1 1 0 1\nv 0 1 0 1 0.5 0.5 0.5\n"
        b"vt 0 0\nvn 0 0 1\ng side\ns 1\nusemtl red\nf 1/1/1 2/1/1 3/1/1 4/1/1\n"
        b"f -4//-1 -3//-1 -2//-1\nf 1/1 2/1 4/1\nl 1 2\np 3\n",
        "continued.obj": b"v 0 0 0\nv 1 \\\n0 0\nv 0 1 0\nf 1 \\\n 2 3 # tri\n",
    },
    "stl": {
        "ascii.stl": b"solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
        b"   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n",
    },
    "ply": {},
}


def binary_stl(header: bytes, tris) -> bytes:
    out = header.ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        out += struct.pack("<3f", 0, 0, 1)
        for c in t:
            out += struct.pack("<3f", *c)
        out += b"\0\0"
    return out


def ply(fmt: str) -> bytes:
    head = (
        f"ply\nformat {fmt} 1.0\ncomment seed\nelement vertex 3\nproperty float x\n"
        "property uchar red\nproperty float y\nproperty float z\nelement face 1\n"
        "property list uchar int vertex_indices\nproperty list uchar float texcoord\n"
        "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    ).encode()
    if fmt == "ascii":
        return head + b"0 1 0 0\n1 2 0 0\n0 3 1 0.5\n3 0 1 2 2 0.5 0.5\n0 1\n"
    e = "<" if fmt == "binary_little_endian" else ">"
    body = b""
    for x, y, z in TRI:
        body += struct.pack(e + "fBff", x, 7, y, z)
    body += struct.pack(e + "B3i", 3, 0, 1, 2) + struct.pack(e + "B2f", 2, 0.5, 0.5)
    body += struct.pack(e + "2i", 0, 1)
    return head + body


SEEDS["stl"]["binary.stl"] = binary_stl(b"binary", [TRI, TRI])
SEEDS["stl"]["binary_solid.stl"] = binary_stl(b"solid but binary", [TRI])
for f in ["ascii", "binary_little_endian", "binary_big_endian"]:
    SEEDS["ply"][f + ".ply"] = ply(f)


def main() -> None:
    shared = os.environ.get("TGRASP_SHARED_MESHES")
    shared = pathlib.Path(shared) if shared else HERE.parent.parent / "shared" / "meshes"
    for target, files in SEEDS.items():
        d = HERE / "corpus" / target
        d.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (d / name).write_bytes(data)
        if shared.is_dir():
            for p in sorted(shared.rglob(f"*.{target}")):
                if p.stat().st_size <= 16_000:
                    (d / f"shared_{p.parent.name}_{p.name}").write_bytes(p.read_bytes())
        print(f"{target}: {len(list(d.iterdir()))} seeds in {d}")


if __name__ == "__main__":
    main()
