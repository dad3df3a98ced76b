#!/usr/bin/env python3
"""Prints a Markdown table from `epivol bench` results.json: speed next to error for every row,
with the source views' PSNR (first and last view) and the memory per output pixel beside the
thesis's formulas (5.1.1-5.1.3: deferred 4 + 34/v, center 7 + 481/v, dual 7 + 951/v bytes).

    python3 scripts/bench-table.py bench-out/results.json [--scene atrium@2] [--views 64]
"""
import argparse
import json


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


# Bytes per output pixel in the thesis's implementation (5.1.1-5.1.3), by pipeline, v views.
THESIS_BYTES = {"deferred": (4, 34), "center": (7, 481), "dual": (7, 951)}


def thesis_bytes(pipeline, views):
    base = pipeline.split("/")[0]
    if base not in THESIS_BYTES:
        return None
    a, b = THESIS_BYTES[base]
    return a + b / views


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--scene", action="append")
    ap.add_argument("--views", type=int, action="append")
    a = ap.parse_args()
    doc = json.load(open(a.results))
    print(f"{doc['date']}, {doc['gl_renderer']}, reference {doc['reference']}, "
          f"{doc['rounds']} interleaved rounds x {doc['frames_per_round']} frames (medians)\n")
    print("| scene | tris | views | size | pipeline | frame ms (median) | x vs ref | frame / F0 "
          "| PSNR mean (min) dB | SSIM mean (min) | holes % | source views dB | bytes/px (thesis) "
          "| stages ms |")
    print("|---|---:|---:|---|---|---:|---:|---:|---|---|---:|---|---|---|")
    for r in doc["results"]:
        if a.scene and r["scene"] not in a.scene:
            continue
        if a.views and r["views"] not in a.views:
            continue
        q = r.get("quality")
        psnr = f"{q['psnr_db']['mean']:.2f} ({q['psnr_db']['min']:.2f})" if q else "reference"
        ssim = f"{q['ssim']['mean']:.4f} ({q['ssim']['min']:.4f})" if q else ""
        holes = fmt(q["hole_fraction"]["mean"] * 100 if q else None, ".3f")
        stages = ", ".join(f"{k} {v:.0f}" for k, v in r["stages_ms"].items())
        pv = q["per_view"] if q else []
        ends = f"{pv[0]['psnr_db']:.1f} / {pv[-1]['psnr_db']:.1f}" if pv else ""
        bpp = r.get("counters", {}).get("memory_bytes_per_output_pixel")
        tb = thesis_bytes(r["pipeline"], r["views"])
        mem = fmt(bpp, ".1f") + (f" ({tb:.1f})" if tb is not None else "")
        print(f"| {r['scene']} | {r['triangles']} | {r['views']} | {r['width']}x{r['height']} "
              f"| {r['pipeline']} | {r['frame_ms']['median']:.1f} | {fmt(r['speedup_vs_reference'], '.2f')} "
              f"| {r['frame_over_f0']:.0f} | {psnr} | {ssim} | {holes} | {ends} | {mem} | {stages} |")


if __name__ == "__main__":
    main()
