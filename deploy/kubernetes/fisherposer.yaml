# FisherPoser Live on Kubernetes: config, NATS (the cluster's pose bus), the daemons'
# Deployment (probes on the health service), Services.
# Sessions live in one replica's memory: a headset's gRPC stream, its UDP datagrams and a
# resume must reach the replica that opened the session (client-IP affinity below). A room's
# subscribers may connect to any replica: every pose also goes to NATS, and Subscribe(room)
# returns the room's sessions of every replica (docs/scaling.md).
apiVersion: v1
kind: ConfigMap
metadata:
  name: fisherposer-config
data:
  config.yaml: |
    grpc:
      listen: 0.0.0.0:50051
    udp:
      listen: 0.0.0.0     # the defaults are loopback only
      port: 50052
    metrics:
      listen: 0.0.0.0
      port: 9464
    model:
      workers: 1
    sessions:
      idle_timeout_s: 30
    cluster:
      nats_url: nats://fisherposer-nats:4222
      heartbeat_s: 1
      directory_ttl_s: 3
---
# One NATS server (the official image; Debian's nats-server 2.9 is what the tests use). For
# production use the upstream Helm chart (nats-io/k8s) with a 3-node cluster, TLS and auth,
# and set cluster.tls_ca / cluster.credentials here.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fisherposer-nats
  labels: { app: fisherposer-nats }
spec:
  replicas: 1
  selector:
    matchLabels: { app: fisherposer-nats }
  template:
    metadata:
      labels: { app: fisherposer-nats }
    spec:
      containers:
        - name: nats
          image: nats:2.9-alpine
          args: ["--port", "4222", "--http_port", "8222"]
          ports:
            - { name: client, containerPort: 4222 }
            - { name: monitor, containerPort: 8222 }
          readinessProbe:
            httpGet: { path: /healthz, port: 8222 }
            periodSeconds: 2
          resources:
            requests: { cpu: 250m, memory: 64Mi }
            limits: { cpu: "1", memory: 256Mi }
---
apiVersion: v1
kind: Service
metadata:
  name: fisherposer-nats
spec:
  selector: { app: fisherposer-nats }
  ports:
    - { name: client, port: 4222, targetPort: client }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fisherposer
  labels: { app: fisherposer }
spec:
  replicas: 2
  selector:
    matchLabels: { app: fisherposer }
  template:
    metadata:
      labels: { app: fisherposer }
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: fisherposer
          image: fisherposer:latest  # deploy/docker/Dockerfile (runs as user fisherposer)
          securityContext: { allowPrivilegeEscalation: false }
          # Each replica's name in the cluster directory is its pod's.
          env:
            - name: POD_NAME
              valueFrom: { fieldRef: { fieldPath: metadata.name } }
          args: ["serve", "--config", "/etc/fisherposer/config.yaml",
                 "--set", "cluster.daemon_id=$(POD_NAME)"]
          ports:
            - { name: grpc, containerPort: 50051, protocol: TCP }
            - { name: udp, containerPort: 50052, protocol: UDP }
            - { name: metrics, containerPort: 9464, protocol: TCP }
          # SERVING only once the model is loaded and warmed up.
          readinessProbe:
            grpc: { port: 50051 }
            periodSeconds: 2
            failureThreshold: 2
          startupProbe:
            grpc: { port: 50051 }
            periodSeconds: 2
            failureThreshold: 60
          livenessProbe:
            httpGet: { path: /healthz, port: 9464 }
            periodSeconds: 10
            failureThreshold: 3
          resources:
            # bench --search on 2 cores: 8 sessions at 60 Hz with p99 <= 20 ms (model v2, docs/performance.md)
            requests: { cpu: "2", memory: 1Gi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: config, mountPath: /etc/fisherposer, readOnly: true }
      volumes:
        - name: config
          configMap: { name: fisherposer-config }
---
apiVersion: v1
kind: Service
metadata:
  name: fisherposer
spec:
  selector: { app: fisherposer }
  # One client address -> one replica, for its gRPC stream, UDP datagrams and resumes.
  sessionAffinity: ClientIP
  sessionAffinityConfig:
    clientIP: { timeoutSeconds: 3600 }
  ports:
    - { name: grpc, port: 50051, targetPort: grpc, protocol: TCP }
    - { name: udp, port: 50052, targetPort: udp, protocol: UDP }
    - { name: metrics, port: 9464, targetPort: metrics, protocol: TCP }
