# A sequence export as an Indexed Job: pod i renders frame range i of `completions` with the
# offline CLI (no daemon), --resume, into a shared volume. A pod that is rescheduled or retried
# redoes only the frames whose quilt is missing; writes are atomic, so a killed pod leaves no
# half file. Set FRAMES (first:last) and the render arguments; the ranges are split like
# `epivol farm slurm` splits them (contiguous, sizes differing by at most one).
apiVersion: batch/v1
kind: Job
metadata:
  name: epivol-sequence
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: render
          image: epivol:latest
          env:
            - {name: FRAMES, value: "0:119"}
            - {name: TASKS, value: "4"}
          command: ["/bin/bash", "-c"]
          args:
            - |
              set -euo pipefail
              first=${FRAMES%%:*}; last=${FRAMES##*:}
              n=$((last - first + 1)); i=$JOB_COMPLETION_INDEX
              size=$((n / TASKS)); extra=$((n % TASKS))
              a=$((first + i * size + (i < extra ? i : extra)))
              b=$((a + size - 1 + (i < extra ? 1 : 0)))
              echo "pod $HOSTNAME: frames $a:$b"
              exec epivol render --scene /scenes/shot.glb --animation --fps 24 \
                --quilt /out/shot.png --frame-range "$a:$b" --resume
          resources:
            limits:
              nvidia.com/gpu: 1
              memory: 16Gi
          volumeMounts:
            - {name: scenes, mountPath: /scenes, readOnly: true}
            - {name: out, mountPath: /out}
      volumes:
        - name: scenes
          persistentVolumeClaim: {claimName: epivol-scenes, readOnly: true}
        - name: out
          persistentVolumeClaim: {claimName: epivol-out}
