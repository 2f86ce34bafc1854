# kubectl apply -k deploy/k8s  (after creating the ustir-token Secret)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ustird.yaml
  - ustir-worker.yaml
