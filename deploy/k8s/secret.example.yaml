# The bearer token ustird requires of every call, and its workers and
# clients send. Make one and load it, rather than applying this file as is:
#   kubectl create secret generic ustir-token --from-literal=token="$(head -c 32 /dev/urandom | base64)"
apiVersion: v1
kind: Secret
metadata:
  name: ustir-token
  labels:
    app.kubernetes.io/part-of: ustir
type: Opaque
stringData:
  token: replace-me-with-a-long-random-token
