# epivold on Kubernetes: a Deployment of GPU pods, each one daemon with its scenes resident, and a
# headless Service so clients see every pod's address (DNS A records) and spread requests over
# them themselves (docs/FARMS.md). Replace the image with one built from this repository
# (deploy/kubernetes/Dockerfile). Binding beyond loopback needs CURVE: the Secret
# `epivold-keys` holds server.key (from `epivol-client keygen --out server`), allow.txt (client
# public keys) and probe.key/probe.pub (a client key on the allow list, for the readiness probe).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: epivold
  labels: {app: epivold}
spec:
  replicas: 2
  selector:
    matchLabels: {app: epivold}
  template:
    metadata:
      labels: {app: epivold}
    spec:
      terminationGracePeriodSeconds: 15
      containers:
        - name: epivold
          image: epivol:latest
          command: ["epivold"]
          args:
            - --bind=tcp://0.0.0.0:7878
            - --curve-secret=/keys/server.key
            - --allow=/keys/allow.txt
            - --scene-root=/scenes
            - --gpu-budget=12GiB
            - --shutdown-timeout=10
          ports:
            - {name: epv1, containerPort: 7878}
          resources:
            limits:
              nvidia.com/gpu: 1
              memory: 16Gi
            requests:
              cpu: "2"
              memory: 8Gi
          # Ready when the daemon answers `ping` (its render thread and GL context are up).
          readinessProbe:
            exec:
              command:
                - epivol-client
                - --server=tcp://127.0.0.1:7878
                - --server-key=/keys/server.pub
                - --client-key=/keys/probe.key
                - --timeout=2
                - --retries=0
                - ping
            initialDelaySeconds: 3
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: ["epivol-client", "--server=tcp://127.0.0.1:7878", "--server-key=/keys/server.pub",
                        "--client-key=/keys/probe.key", "--timeout=5", "--retries=1", "ping"]
            initialDelaySeconds: 30
            periodSeconds: 30
            timeoutSeconds: 15
          volumeMounts:
            - {name: keys, mountPath: /keys, readOnly: true}
            - {name: scenes, mountPath: /scenes, readOnly: true}
      volumes:
        - name: keys
          secret: {secretName: epivold-keys, defaultMode: 0400}
        - name: scenes
          persistentVolumeClaim: {claimName: epivol-scenes, readOnly: true}
---
# Headless: no virtual IP and no kube-proxy balancing. ZeroMQ keeps long-lived connections, so
# a balancing proxy would pin a client to one pod anyway; clients resolve every pod and choose.
apiVersion: v1
kind: Service
metadata:
  name: epivold
spec:
  clusterIP: None
  selector: {app: epivold}
  ports:
    - {name: epv1, port: 7878, targetPort: epv1}
