"""Structural checks of deploy/k8s: no Kubernetes schema validator that runs
without a cluster is in Debian's archive or on npm, so this checks what a
wrong manifest would break: the objects' API versions, that selectors select
the pods they are meant to, that ports, probes, volumes and Secrets refer to
what exists, and that every flag given to ustird and ustir-worker is one the
binaries take (their --help).

Env: USTIRD, USTIR_WORKER (binaries), K8S_DIR (the manifests)."""

import os
import re
import subprocess
import unittest

import yaml

K8S = os.environ.get("K8S_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "deploy", "k8s"))

# kind -> apiVersion of the objects the manifests may hold.
API = {
    "Service": "v1",
    "Secret": "v1",
    "StatefulSet": "apps/v1",
    "Deployment": "apps/v1",
    "NetworkPolicy": "networking.k8s.io/v1",
    "Kustomization": "kustomize.config.k8s.io/v1beta1",
}


def load(name):
    with open(os.path.join(K8S, name)) as f:
        return [d for d in yaml.safe_load_all(f) if d]


def objects():
    out = []
    for name in sorted(os.listdir(K8S)):
        if name.endswith(".yaml"):
            out += [(name, d) for d in load(name)]
    return out


def of_kind(kind):
    return [d for _, d in objects() if d["kind"] == kind]


def one(kind, name):
    found = [d for d in of_kind(kind) if d["metadata"]["name"] == name]
    if len(found) != 1:
        raise AssertionError(f"{len(found)} {kind} named {name}")
    return found[0]


def container(workload):
    (c,) = workload["spec"]["template"]["spec"]["containers"]
    return c


def arg(c, flag):
    args = c["args"]
    return args[args.index(flag) + 1] if flag in args else None


def help_flags(binary):
    text = subprocess.run([binary, "--help"], capture_output=True, text=True, check=True).stdout
    return set(re.findall(r"(--[a-z][a-z0-9-]*)", text))


class Manifests(unittest.TestCase):
    def test_every_object_has_a_known_kind_and_its_api_version(self):
        for name, d in objects():
            with self.subTest(file=name, kind=d.get("kind")):
                self.assertIn(d.get("kind"), API)
                self.assertEqual(d.get("apiVersion"), API[d["kind"]])
                if d["kind"] != "Kustomization":
                    self.assertTrue(d["metadata"]["name"])

    def test_kustomization_lists_the_workloads_and_not_the_example_secret(self):
        (k,) = load("kustomization.yaml")
        for r in k["resources"]:
            self.assertTrue(os.path.exists(os.path.join(K8S, r)), r)
        self.assertIn("ustird.yaml", k["resources"])
        self.assertIn("ustir-worker.yaml", k["resources"])
        self.assertNotIn("secret.example.yaml", k["resources"])

    def test_workload_selectors_select_their_own_pods(self):
        for kind in ("StatefulSet", "Deployment"):
            for w in of_kind(kind):
                with self.subTest(workload=w["metadata"]["name"]):
                    labels = w["spec"]["template"]["metadata"]["labels"]
                    for k, v in w["spec"]["selector"]["matchLabels"].items():
                        self.assertEqual(labels.get(k), v)

    def test_the_service_reaches_ustird_on_its_grpc_port(self):
        svc = one("Service", "ustird")
        sts = one("StatefulSet", "ustird")
        self.assertEqual(sts["spec"]["serviceName"], "ustird")
        self.assertEqual(sts["spec"]["replicas"], 1, "one daemon per database")
        pod_labels = sts["spec"]["template"]["metadata"]["labels"]
        for k, v in svc["spec"]["selector"].items():
            self.assertEqual(pod_labels.get(k), v)
        c = container(sts)
        ports = {p["name"]: p["containerPort"] for p in c["ports"]}
        (sp,) = svc["spec"]["ports"]
        self.assertIn(sp["targetPort"], ports)
        listen = arg(c, "--listen")
        self.assertEqual(int(listen.rsplit(":", 1)[1]), ports[sp["targetPort"]])
        for probe in ("readinessProbe", "livenessProbe"):
            self.assertEqual(c[probe]["grpc"]["port"], ports[sp["targetPort"]], probe)

    def test_workers_point_at_the_service_and_ustird_runs_none_itself(self):
        svc = one("Service", "ustird")
        c = container(one("Deployment", "ustir-worker"))
        host, port = arg(c, "--server").rsplit(":", 1)
        self.assertEqual(host, svc["metadata"]["name"])
        self.assertEqual(int(port), svc["spec"]["ports"][0]["port"])
        self.assertEqual(arg(container(one("StatefulSet", "ustird")), "--workers"), "0")
        # The worker's threads are the CPUs it asks for.
        self.assertEqual(int(arg(c, "--threads")), int(c["resources"]["requests"]["cpu"]))

    def test_the_database_lives_on_the_persistent_volume(self):
        sts = one("StatefulSet", "ustird")
        claims = {t["metadata"]["name"] for t in sts["spec"]["volumeClaimTemplates"]}
        c = container(sts)
        db = arg(c, "--db")
        mounts = {m["mountPath"]: m["name"] for m in c["volumeMounts"]}
        under = [p for p in mounts if db.startswith(p.rstrip("/") + "/")]
        self.assertTrue(under, f"--db {db} is on no mounted volume")
        self.assertIn(mounts[under[0]], claims)

    def test_every_mount_has_a_volume_and_the_token_comes_from_the_secret(self):
        (secret,) = load("secret.example.yaml")
        for kind in ("StatefulSet", "Deployment"):
            for w in of_kind(kind):
                with self.subTest(workload=w["metadata"]["name"]):
                    spec = w["spec"]["template"]["spec"]
                    volumes = {v["name"]: v for v in spec.get("volumes", [])}
                    claims = {t["metadata"]["name"] for t in w["spec"].get("volumeClaimTemplates", [])}
                    c = container(w)
                    for m in c["volumeMounts"]:
                        self.assertTrue(m["name"] in volumes or m["name"] in claims, m["name"])
                    token = arg(c, "--token-file")
                    self.assertIsNotNone(token, "every ustir pod sends or checks the token")
                    mount = next(m for m in c["volumeMounts"] if token.startswith(m["mountPath"] + "/"))
                    vol = volumes[mount["name"]]
                    self.assertEqual(vol["secret"]["secretName"], secret["metadata"]["name"])
                    self.assertIn(token[len(mount["mountPath"]) + 1:], secret["stringData"])
                    # The pod's user reads it through the group.
                    self.assertEqual(spec["securityContext"]["fsGroup"], spec["securityContext"]["runAsUser"])
                    self.assertTrue(vol["secret"]["defaultMode"] & 0o040)

    def test_plaintext_inside_the_cluster_only_with_a_token_and_a_network_policy(self):
        c = container(one("StatefulSet", "ustird"))
        if "--insecure" in c["args"]:
            self.assertIsNotNone(arg(c, "--token-file"))
            policy = one("NetworkPolicy", "ustird")
            sel = policy["spec"]["podSelector"]["matchLabels"]
            pod_labels = one("StatefulSet", "ustird")["spec"]["template"]["metadata"]["labels"]
            for k, v in sel.items():
                self.assertEqual(pod_labels.get(k), v)
            worker_labels = one("Deployment", "ustir-worker")["spec"]["template"]["metadata"]["labels"]
            (rule,) = policy["spec"]["ingress"]
            allowed = rule["from"][0]["podSelector"]["matchLabels"]
            for k, v in allowed.items():
                self.assertEqual(worker_labels.get(k), v, "workers may reach ustird")

    def test_every_flag_is_one_the_binary_takes(self):
        for kind, name, env in (("StatefulSet", "ustird", "USTIRD"), ("Deployment", "ustir-worker", "USTIR_WORKER")):
            binary = os.environ.get(env)
            if not binary:
                self.skipTest(f"{env} not set: the binaries' --help is not checked")
            flags = help_flags(binary)
            c = container(one(kind, name))
            self.assertEqual(os.path.basename(c["command"][0]), os.path.basename(binary))
            for a in c["args"]:
                if a.startswith("--"):
                    with self.subTest(binary=name, flag=a):
                        self.assertIn(a, flags)


if __name__ == "__main__":
    unittest.main()
