# Exec workers as a Job: `parallelism` pods at once, each running `besd run` for up to 20
# trials of deploy/example's objective (put your own image and command in its place).
#
#   kubectl create configmap besd-example --from-file=deploy/example/
#   kubectl apply -f deploy/kubernetes/workers.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: besd-workers
  labels:
    app.kubernetes.io/name: besd
spec:
  parallelism: 8
  completions: 8
  backoffLimit: 16
  template:
    metadata:
      labels:
        app.kubernetes.io/name: besd
        app.kubernetes.io/component: worker
    spec:
      # A restarted container keeps its pod's name, so it gets its live trials back first.
      restartPolicy: OnFailure
      # SIGTERM: the worker gives its trial back and kills the command.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsUser: 10001
        runAsNonRoot: true
      containers:
        - name: worker
          image: besd:latest
          command:
            ["besd", "run", "--server", "http://besd:8080", "--study", "demo",
             "--spec", "/example/study.json", "--max-trials", "20", "--timeout", "600",
             "--worker", "$(POD_NAME)", "--", "sh", "/example/objective.sh"]
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: BESD_TOKEN
              valueFrom:
                secretKeyRef:
                  name: besd-token
                  key: token
          resources:
            requests:
              cpu: 500m
              memory: 128Mi
          volumeMounts:
            - name: example
              mountPath: /example
              readOnly: true
      volumes:
        - name: example
          configMap:
            name: besd-example
