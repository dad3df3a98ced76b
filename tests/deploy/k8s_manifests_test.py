#!/usr/bin/env python3
"""Checks deploy/kubernetes/ (and deploy/slurm/render-array.sbatch's ranges) without a cluster: the YAML parses, the objects are the ones
docs/FARMS.md describes (GPU requests, a ping readiness probe, a headless Service, an Indexed
Job), and the Job's frame-range arithmetic, run by bash with a stand-in `epivol`, covers every
frame exactly once in contiguous ranges like `epivol farm slurm`. Exit 77 (skip) without PyYAML.
"""
import os
import subprocess
import sys
import tempfile

try:
    import yaml
except ImportError:
    print("SKIPPED: PyYAML missing (Debian: python3-yaml, see scripts/install-deps.sh)")
    sys.exit(77)

root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "deploy", "kubernetes")
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)


docs = {}
for name in ("epivold.yaml", "sequence-job.yaml"):
    with open(os.path.join(root, name)) as f:
        for d in yaml.safe_load_all(f):
            docs[(d["kind"], d["metadata"]["name"])] = d

dep = docs.get(("Deployment", "epivold"))
check(dep is not None, "Deployment epivold")
if dep:
    c = dep["spec"]["template"]["spec"]["containers"][0]
    check(c["resources"]["limits"].get("nvidia.com/gpu") == 1, "daemon GPU limit")
    check(c["readinessProbe"]["exec"]["command"][-1] == "ping", "readiness through ping")
    check(dep["spec"]["selector"]["matchLabels"] == dep["spec"]["template"]["metadata"]["labels"], "selector")
svc = docs.get(("Service", "epivold"))
check(svc is not None and svc["spec"].get("clusterIP") == "None", "headless Service")
job = docs.get(("Job", "epivol-sequence"))
check(job is not None and job["spec"]["completionMode"] == "Indexed", "Indexed Job")

if job:
    spec = job["spec"]
    c = spec["template"]["spec"]["containers"][0]
    check(c["resources"]["limits"].get("nvidia.com/gpu") == 1, "job GPU limit")
    script = c["args"][0]
    env = {e["name"]: e["value"] for e in c["env"]}
    with tempfile.TemporaryDirectory() as tmp:
        fake = os.path.join(tmp, "epivol")
        with open(fake, "w") as f:
            f.write('#!/bin/sh\nwhile [ $# -gt 0 ]; do [ "$1" = --frame-range ] && echo "$2"; shift; done\n')
        os.chmod(fake, 0o755)
        for frames, tasks in ((env["FRAMES"], env["TASKS"]), ("0:9", "4"), ("5:6", "2"), ("3:3", "1")):
            covered = []
            for i in range(int(tasks)):
                run_env = dict(os.environ, PATH=tmp + ":" + os.environ["PATH"], FRAMES=frames,
                               TASKS=tasks, JOB_COMPLETION_INDEX=str(i), HOSTNAME="pod%d" % i)
                out = subprocess.run(["bash", "-c", script], env=run_env, capture_output=True, text=True)
                check(out.returncode == 0, "job script ran for %s index %d: %s" % (frames, i, out.stderr))
                a, b = (int(x) for x in out.stdout.strip().splitlines()[-1].split(":"))
                covered += list(range(a, b + 1))
            first, last = (int(x) for x in frames.split(":"))
            check(covered == list(range(first, last + 1)), "frames %s over %s tasks: got %s" % (frames, tasks, covered))

# deploy/slurm/render-array.sbatch splits the same way (run by bash, outside Slurm).
sbatch = os.path.join(root, "..", "slurm", "render-array.sbatch")
with tempfile.TemporaryDirectory() as tmp:
    fake = os.path.join(tmp, "epivol")
    with open(fake, "w") as f:
        f.write('#!/bin/sh\nwhile [ $# -gt 0 ]; do [ "$1" = --frame-range ] && echo "$2"; shift; done\n')
    os.chmod(fake, 0o755)
    for frames, tasks in (("0:119", 4), ("0:9", 4), ("7:8", 3)):
        covered = []
        for i in range(tasks):
            run_env = dict(os.environ, EPIVOL=fake, FRAMES=frames, TASKS=str(tasks), SLURM_ARRAY_TASK_ID=str(i))
            out = subprocess.run(["bash", sbatch, "--quilt", "q.png"], env=run_env, capture_output=True, text=True)
            check(out.returncode == 0, "render-array.sbatch %s task %d: %s" % (frames, i, out.stderr))
            last_line = out.stdout.strip().splitlines()[-1]
            if ":" in last_line and not last_line.startswith("task"):
                a, b = (int(x) for x in last_line.split(":"))
                covered += list(range(a, b + 1))
        first, last = (int(x) for x in frames.split(":"))
        check(covered == list(range(first, last + 1)), "sbatch frames %s over %d tasks: %s" % (frames, tasks, covered))

if failures:
    print("FAIL:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("PASS: %d objects, Indexed Job ranges cover every frame once" % len(docs))
