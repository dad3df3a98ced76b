#!/usr/bin/env python3
"""Writes the fuzzer's seed corpus: valid messages of every type both ways and interesting
malformed ones, in decode_fuzzer.cpp's input format (per frame: 2-byte little-endian length, then
the bytes). Rerun after a protocol change and commit the result:
    python3 protocol/fuzz/make_corpus.py protocol/fuzz/corpus
"""
import json
import pathlib
import struct
import sys

MAGIC = b"EPV1"


def frames(*parts):
    out = b""
    for part in parts:
        data = part if isinstance(part, bytes) else json.dumps(part, separators=(",", ":")).encode()
        out += struct.pack("<H", len(data)) + data
    return out


def msg(header, *payload):
    return frames(MAGIC, header, *payload)


RENDER = {"type": "render", "id": "r1", "scene": "atrium", "size": [64, 48], "pipeline": "center",
          "rail": {"center": [0, 1.5, 5], "target": [0, 1.5, 0], "up": [0, 1, 0], "baseline": 0.5,
                   "views": 8, "fov_deg": 40, "focus": 5, "near": 0.1, "far": 100},
          "output": {"kind": "quilt", "format": "png", "grid": [4, 2]}}


def render(**changes):
    header = json.loads(json.dumps(RENDER))
    for path, value in changes.items():
        target = header
        keys = path.split("__")
        for key in keys[:-1]:
            target = target[key]
        if value is None:
            target.pop(keys[-1])
        else:
            target[keys[-1]] = value
    return msg(header)


CALIBRATION = {"pitch": {"value": 52.58}, "slope": {"value": -7.02}, "center": {"value": 0.43},
               "DPI": {"value": 324}, "screenW": {"value": 1536}, "screenH": {"value": 2048},
               "flipImageX": {"value": 0}, "invView": {"value": 1}, "viewCone": {"value": 40},
               "serial": "LKG-P"}


def calibration(**changes):
    out = json.loads(json.dumps(CALIBRATION))
    for key, value in changes.items():
        if value is None:
            out.pop(key)
        else:
            out[key] = value
    return out


def native(**changes):
    return {"kind": "native", "format": "png", "calibration": calibration(**changes)}


RGBA_2x2 = bytes(range(16))
SEEDS = {
    # Requests, valid.
    "req_ping": msg({"type": "ping", "id": "p1"}),
    "req_load_path": msg({"type": "load_scene", "id": "l1", "name": "a", "path": "scenes/a.glb"}),
    "req_load_builtin": msg({"type": "load_scene", "id": "l2", "name": "b", "builtin": "atrium",
                             "detail": 2}),
    "req_load_glb": msg({"type": "load_scene", "id": "l3", "name": "c", "format": "glb"},
                        b"glTF\x02\x00\x00\x00", b"\x10\x00\x00\x00JSON"),
    "req_unload": msg({"type": "unload_scene", "id": "u1", "name": "a"}),
    "req_list": msg({"type": "list_scenes", "id": "s1"}),
    "req_render_full": render(),
    "req_render_minimal": msg({"type": "render", "id": "r2", "scene": "s", "size": [1, 1],
                               "pipeline": "deferred", "rail": {"views": 1},
                               "output": {"kind": "slices", "format": "rgba8"}}),
    "req_render_slices_exr": render(output={"kind": "slices", "format": "exr"},
                                    rail__focus=None, pipeline="dual"),
    "req_render_settings": render(output={"kind": "quilt", "format": "exr", "grid": [4, 2]},
                                  ssao=True, specular=True, depth=True, max_layers=4,
                                  depth_offset=False, layer_reduction=False, coalesce=False,
                                  interpolator="geometry", acquisition="single-pass",
                                  fragment_budget=64.5, visibility=True, spec_mode="piecewise",
                                  spec_splits=8, coverage="point"),
    "req_render_device": msg({"type": "render", "id": "r3", "scene": "s", "device": "portrait",
                              "pipeline": "dual", "rail": {"focus": 2},
                              "output": {"kind": "quilt", "format": "png"}}),
    "req_render_view_cone": render(rail__baseline=None, rail__view_cone=35, device="go"),
    "req_render_native": render(output=native(), refocus=4.5),
    "req_render_native_exr_no_cone": render(output={"kind": "native", "format": "exr",
                                                    "calibration": calibration(viewCone=None)}),
    "req_render_refocus_slices": render(output={"kind": "slices", "format": "rgba8"}, refocus=2),
    "req_cancel": msg({"type": "cancel", "id": "c1", "target": "r1"}),
    "req_stats": msg({"type": "stats", "id": "t1"}),
    # Requests, malformed.
    "bad_magic_version": frames(b"EPV2", {"type": "ping", "id": "p"}),
    "bad_magic": frames(b"EPVX", {"type": "ping", "id": "p"}),
    "bad_no_header": frames(MAGIC),
    "bad_empty_header": frames(MAGIC, b""),
    "bad_not_json": frames(MAGIC, b'{"type":"ping",'),
    "bad_array": frames(MAGIC, b"[1,2,3]"),
    "bad_utf8": frames(MAGIC, b'{"type":"ping","id":"\xc0\xaf"}'),
    "bad_duplicate_key": frames(MAGIC, b'{"type":"ping","id":"a","id":"b"}'),
    "bad_deep": frames(MAGIC, b'{"type":"ping","id":"p","x":' + b"[" * 20 + b"]" * 20 + b"}"),
    "bad_huge_number": frames(MAGIC, b'{"type":"ping","id":"p","x":1e400}'),
    "bad_id_long": msg({"type": "ping", "id": "x" * 65}),
    "bad_id_null": msg({"type": "ping", "id": None}),
    "bad_unknown_type": msg({"type": "teleport", "id": "k"}),
    "bad_unknown_field": msg({"type": "ping", "id": "k", "verbose": True}),
    "bad_views_float": frames(MAGIC, json.dumps(RENDER).replace('"views": 8', '"views": 8.0')
                              .encode()),
    "bad_views_huge": frames(MAGIC, json.dumps(RENDER).replace('"views": 8', '"views": 1e300')
                             .encode()),
    "bad_views_limit": render(rail__views=100000, output={"kind": "slices", "format": "png"}),
    "bad_size_zero": render(size=[0, 48]),
    "bad_grid_small": render(output__grid=[2, 2]),
    "bad_rail_half": render(rail__target=None),
    "bad_device": render(device="hololamp"),
    "bad_depth_png": render(depth=True),
    "bad_max_layers": render(max_layers=65),
    "bad_interpolator": render(interpolator="fast"),
    "bad_spec_splits": render(specular=True, spec_mode="piecewise", spec_splits=33),
    "bad_spec_mode_no_specular": render(spec_mode="piecewise"),
    "bad_coverage": render(coverage="edges"),
    "bad_fragment_budget": render(fragment_budget=-1),
    "bad_view_cone_baseline": render(rail__view_cone=30),
    "bad_view_cone_no_focus": render(rail__focus=None, rail__baseline=None, rail__view_cone=30),
    "bad_refocus_zero": render(refocus=0),
    "bad_refocus_string": render(refocus="4"),
    "bad_native_no_calibration": render(output={"kind": "native", "format": "png"}),
    "bad_native_calibration_string": render(output={"kind": "native", "format": "png",
                                                    "calibration": "visual.json"}),
    "bad_native_missing_slope": render(output=native(slope=None)),
    "bad_native_bare_number": render(output=native(DPI=324)),
    "bad_native_half_pixel": render(output=native(screenW={"value": 1536.5})),
    "bad_native_inv_view": render(output=native(invView={"value": 2})),
    "bad_native_huge_panel": render(output=native(screenW={"value": 16384},
                                                  screenH={"value": 16384})),
    "bad_native_grid": render(output=dict(native(), grid=[4, 2])),
    "bad_calibration_on_quilt": render(output__calibration=CALIBRATION),
    "bad_native_depth": render(output=dict(native(), format="exr"), depth=True),
    "bad_path_dotdot": msg({"type": "load_scene", "id": "l", "name": "a", "path": "../etc/passwd"}),
    "bad_path_absolute": msg({"type": "load_scene", "id": "l", "name": "a", "path": "/etc/passwd"}),
    "bad_glb_no_payload": msg({"type": "load_scene", "id": "l", "name": "a", "format": "glb"}),
    "bad_ping_payload": msg({"type": "ping", "id": "p"}, b"x"),
    # Replies, valid.
    "rep_pong": msg({"type": "pong", "id": "p1", "version": "0.1.0", "gl_renderer": "llvmpipe",
                     "uptime_s": 1.5}),
    "rep_scene_loaded": msg({"type": "scene_loaded", "id": "l1", "name": "a", "triangles": 12,
                             "gpu_bytes": 4096}),
    "rep_scene_unloaded": msg({"type": "scene_unloaded", "id": "u1"}),
    "rep_scenes": msg({"type": "scenes", "id": "s1",
                       "scenes": [{"name": "a", "triangles": 12, "gpu_bytes": 4096}]}),
    "rep_accepted": msg({"type": "accepted", "id": "r1", "views": 8}),
    "rep_slice_rgba8": msg({"type": "slice", "id": "r1", "view": 0, "width": 2, "height": 2,
                            "format": "rgba8"}, RGBA_2x2[:10], RGBA_2x2[10:]),
    "rep_quilt": msg({"type": "quilt", "id": "r1", "cols": 4, "rows": 2, "aspect": 0.75,
                      "format": "png", "suffix": "_qs4x2a0.75"}, b"\x89PNG\r\n\x1a\n"),
    "rep_native_png": msg({"type": "native", "id": "r1", "width": 1536, "height": 2048,
                           "format": "png"}, b"\x89PNG\r\n\x1a\n"),
    "rep_native_rgba8": msg({"type": "native", "id": "r1", "width": 2, "height": 2,
                             "format": "rgba8"}, RGBA_2x2),
    "rep_done": msg({"type": "done", "id": "r1", "views": 8, "frame_ms": 12.5,
                     "stages_ms": {"acquire": 2.5, "interpolate": 8, "slice": 2}}),
    "rep_cancelled": msg({"type": "cancelled", "id": "c1"}),
    "rep_stats": msg({"type": "stats", "id": "t1", "queue_depth": 0, "active": 1, "scenes": 2,
                      "served": 10, "errors": 1, "uptime_s": 60}),
    "rep_error": msg({"type": "error", "id": "r1", "code": "CANCELLED",
                      "message": "cancelled by c1", "retryable": False}),
    "rep_error_null_id": msg({"type": "error", "id": None, "code": "BAD_REQUEST",
                              "message": "header is not valid JSON", "retryable": False}),
    "rep_error_duplicate_id": msg({"type": "error", "id": None, "code": "DUPLICATE_ID",
                                   "message": "id in use", "retryable": False,
                                   "duplicate_id": "r1"}),
    # Replies, malformed.
    "bad_rep_rgba8_size": msg({"type": "slice", "id": "r1", "view": 0, "width": 2, "height": 2,
                               "format": "rgba8"}, b"short"),
    "bad_rep_native_rgba8_size": msg({"type": "native", "id": "r1", "width": 2, "height": 2,
                                      "format": "rgba8"}, b"short"),
    "bad_rep_code": msg({"type": "error", "id": "r1", "code": "OOPS", "message": "m",
                         "retryable": True}),
}


def main():
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "protocol/fuzz/corpus")
    out.mkdir(parents=True, exist_ok=True)
    for old in out.iterdir():
        old.unlink()
    for name, data in SEEDS.items():
        (out / name).write_bytes(data)
    print(f"wrote {len(SEEDS)} seeds to {out}")


if __name__ == "__main__":
    main()
