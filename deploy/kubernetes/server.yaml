# The besd server: one replica (one SQLite writer owns the database) on a persistent volume,
# behind the Service "besd" that the workers reach at http://besd:8080.
#
#   kubectl create secret generic besd-token --from-literal=token=$(openssl rand -hex 16)
#   kubectl apply -f deploy/kubernetes/server.yaml
apiVersion: v1
kind: Service
metadata:
  name: besd
  labels:
    app.kubernetes.io/name: besd
spec:
  selector:
    app.kubernetes.io/name: besd
    app.kubernetes.io/component: server
  ports:
    - name: http
      port: 8080
      targetPort: http
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: besd
  labels:
    app.kubernetes.io/name: besd
spec:
  serviceName: besd
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: besd
      app.kubernetes.io/component: server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: besd
        app.kubernetes.io/component: server
    spec:
      # SIGTERM: running requests finish and queued writes commit.
      terminationGracePeriodSeconds: 30
      securityContext:
        # The image's user; fsGroup makes the volume writable by it.
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        runAsNonRoot: true
      containers:
        - name: besd
          image: besd:latest
          command: ["besd", "serve", "--addr", "0.0.0.0:8080", "--db", "/data/besd.db"]
          env:
            - name: BESD_TOKEN
              valueFrom:
                secretKeyRef:
                  name: besd-token
                  key: token
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:
            exec:
              command: ["besd", "healthcheck", "--addr", "127.0.0.1:8080"]
            periodSeconds: 10
          livenessProbe:
            exec:
              command: ["besd", "healthcheck", "--addr", "127.0.0.1:8080"]
            initialDelaySeconds: 10
            periodSeconds: 30
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: data
              mountPath: /data
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 1Gi
