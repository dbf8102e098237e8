# FisherPoser Live on Kubernetes: config, Deployment (probes on the health service), Service.
# Sessions live in one replica's memory: a headset's gRPC stream, its UDP datagrams and a
# resume must reach the replica that opened the session, and a room's subscribers must watch
# the replica its players use. See docs/deployment.md ("scaling out").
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
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fisherposer
  labels: { app: fisherposer }
spec:
  replicas: 1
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
          image: fisherposer:latest
          args: ["serve", "--config", "/etc/fisherposer/config.yaml"]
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
            # bench on 2 cores: 3 sessions at 60 Hz with p99 <= 20 ms (docs/performance.md)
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
