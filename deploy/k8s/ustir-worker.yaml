# ustir-worker: leases jobs from ustird and runs them, one at a time, on
# its pod's CPUs. Scale with `kubectl scale deployment/ustir-worker
# --replicas=N`. A pod that is deleted gets SIGTERM and hands back a
# checkpoint of its job; a node that dies loses its workers' leases after
# ustird's --lease-timeout, and their jobs resume from their last sample
# on the other workers.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ustir-worker
  labels:
    app.kubernetes.io/name: ustir-worker
    app.kubernetes.io/part-of: ustir
spec:
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: ustir-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: ustir-worker
        app.kubernetes.io/part-of: ustir
    spec:
      securityContext:
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      # Time to take and send a checkpoint of a 5000-grain job (a few MB).
      terminationGracePeriodSeconds: 60
      containers:
        - name: ustir-worker
          image: ustir:latest
          command: ["/usr/local/bin/ustir-worker"]
          args:
            - --server
            - ustird:50051
            - --name
            - $(POD_NAME)
            - --threads
            - "2"
            - --token-file
            - /etc/ustir/token/token
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            - name: token
              mountPath: /etc/ustir/token
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: ustir-token
            defaultMode: 0440  # group-readable: fsGroup 10001
