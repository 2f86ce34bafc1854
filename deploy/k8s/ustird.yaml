# ustird: the queue, the store and the streams, as a StatefulSet of one
# with its SQLite database on a persistent volume (one daemon per database:
# ustird holds a lock on it). It runs no jobs itself (--workers 0): the
# ustir-worker Deployment does, and scales.
#
# Inside the cluster ustird listens without TLS (--insecure) so that the
# kubelet's gRPC probes (plaintext) reach its health service; every ustir
# call still needs the bearer token from the ustir-token Secret, and the
# NetworkPolicy below lets only ustir pods in. Traffic from outside the
# cluster goes through TLS at an ingress, or give ustird --tls-cert and
# --tls-key and probe with an exec probe instead.
apiVersion: v1
kind: Service
metadata:
  name: ustird
  labels:
    app.kubernetes.io/name: ustird
    app.kubernetes.io/part-of: ustir
spec:
  selector:
    app.kubernetes.io/name: ustird
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: ustird
  labels:
    app.kubernetes.io/name: ustird
    app.kubernetes.io/part-of: ustir
spec:
  serviceName: ustird
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: ustird
  template:
    metadata:
      labels:
        app.kubernetes.io/name: ustird
        app.kubernetes.io/part-of: ustir
    spec:
      securityContext:
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      # SIGTERM: ustird takes its workers' hand-backs and checkpoints.
      terminationGracePeriodSeconds: 60
      containers:
        - name: ustird
          image: ustir:latest
          command: ["/usr/local/bin/ustird"]
          args:
            - --listen
            - 0.0.0.0:50051
            - --db
            - /var/lib/ustir/ustir.db
            - --workers
            - "0"
            - --insecure
            - --token-file
            - /etc/ustir/token/token
            - --lease-timeout
            - "30"
            - --heartbeat-interval
            - "5"
          ports:
            - name: grpc
              containerPort: 50051
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            initialDelaySeconds: 10
            periodSeconds: 20
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              memory: 4Gi
          volumeMounts:
            - name: data
              mountPath: /var/lib/ustir
            - name: token
              mountPath: /etc/ustir/token
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: ustir-token
            defaultMode: 0440  # group-readable: fsGroup 10001
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 20Gi
---
# Only ustir's own pods (workers, clients labelled part-of: ustir) reach ustird.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: ustird
  labels:
    app.kubernetes.io/part-of: ustir
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: ustird
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/part-of: ustir
      ports:
        - port: 50051
