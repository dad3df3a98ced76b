#!/usr/bin/env python3
"""Writes scenes/steps.gltf: a small real glTF 2.0 scene (boxes on a floor, one material each,
positions, normals and indices in one embedded buffer) for the README's commands and the loader
tests, generated here so it can ship under CC0. Usage: python3 scripts/make-demo-scene.py [OUT]"""
import base64
import json
import struct
import sys

# (centre, size, base colour RGBA, metallic, roughness)
BOXES = [
    ((0.0, -0.05, 0.0), (4.0, 0.1, 3.0), (0.80, 0.78, 0.72, 1), 0.0, 0.9),   # floor
    ((-1.2, 0.25, 0.3), (0.5, 0.5, 0.5), (0.85, 0.20, 0.15, 1), 0.0, 0.4),  # red step
    ((-0.5, 0.45, -0.2), (0.5, 0.9, 0.5), (0.95, 0.75, 0.20, 1), 0.0, 0.5),  # yellow
    ((0.2, 0.65, 0.1), (0.5, 1.3, 0.5), (0.20, 0.55, 0.85, 1), 0.2, 0.3),   # blue
    ((0.9, 0.85, -0.4), (0.5, 1.7, 0.5), (0.25, 0.70, 0.35, 1), 0.0, 0.6),  # green
    ((1.5, 0.2, 0.8), (0.4, 0.4, 0.4), (0.90, 0.90, 0.92, 1), 0.9, 0.2),    # metal cube
]

FACES = [  # normal, two in-plane axes
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (0, 0, 1), (1, 0, 0)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
]


def box(centre, size):
    positions, normals, indices = [], [], []
    for n, u, v in FACES:
        base = len(positions)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = [centre[i] + 0.5 * size[i] * (n[i] + su * u[i] + sv * v[i]) for i in range(3)]
            positions.append(p)
            normals.append(n)
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return positions, normals, indices


def main(out):
    blob = bytearray()
    gltf = {"asset": {"version": "2.0", "generator": "epivol scripts/make-demo-scene.py",
                      "copyright": "CC0-1.0"},
            "scene": 0, "scenes": [{"nodes": []}], "nodes": [], "meshes": [], "materials": [],
            "accessors": [], "bufferViews": [], "buffers": []}

    def view(data, target):
        while len(blob) % 4:
            blob.append(0)
        gltf["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data),
                                    "target": target})
        blob.extend(data)
        return len(gltf["bufferViews"]) - 1

    for i, (centre, size, colour, metallic, roughness) in enumerate(BOXES):
        positions, normals, indices = box(centre, size)
        pv = view(b"".join(struct.pack("<3f", *p) for p in positions), 34962)
        nv = view(b"".join(struct.pack("<3f", *n) for n in normals), 34962)
        iv = view(struct.pack("<%dH" % len(indices), *indices), 34963)
        lo = [min(p[k] for p in positions) for k in range(3)]
        hi = [max(p[k] for p in positions) for k in range(3)]
        acc = gltf["accessors"]
        acc.append({"bufferView": pv, "componentType": 5126, "count": len(positions),
                    "type": "VEC3", "min": lo, "max": hi})
        acc.append({"bufferView": nv, "componentType": 5126, "count": len(normals), "type": "VEC3"})
        acc.append({"bufferView": iv, "componentType": 5123, "count": len(indices), "type": "SCALAR"})
        gltf["materials"].append({"name": "box%d" % i, "pbrMetallicRoughness": {
            "baseColorFactor": list(colour), "metallicFactor": metallic,
            "roughnessFactor": roughness}})
        gltf["meshes"].append({"name": "box%d" % i, "primitives": [{
            "attributes": {"POSITION": len(acc) - 3, "NORMAL": len(acc) - 2},
            "indices": len(acc) - 1, "material": i}]})
        gltf["nodes"].append({"name": "box%d" % i, "mesh": i})
        gltf["scenes"][0]["nodes"].append(i)
    gltf["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                            + base64.b64encode(bytes(blob)).decode()})
    with open(out, "w") as f:
        json.dump(gltf, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "scenes/steps.gltf")
