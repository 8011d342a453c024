#!/usr/bin/env bash
# Checks the Kubernetes manifests in deploy/k8s/ (issue 15). No cluster is
# available here, so this validates instead of running:
#   1. every document against the official Kubernetes OpenAPI schemas (strict:
#      unknown fields are errors), for Kubernetes 1.33 (the oldest release with
#      backoffLimitPerIndex GA) and 1.37, with the PyPI package
#      `kubernetes-validate` (it bundles the schemas; installed into a venv
#      under ~/.cache/orchard, reused on later runs);
#   2. that a deliberately broken copy is rejected (the validator is not a no-op);
#   3. what the schema cannot see: the Job is Indexed, its shard count equals
#      `completions`, the shard comes from JOB_COMPLETION_INDEX, and the
#      shards and the merge mount the same PersistentVolumeClaim.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
k8s=$repo/deploy/k8s
say() { echo "test-k8s: $*" >&2; }

version=1.37.0
venv=${XDG_CACHE_HOME:-$HOME/.cache}/orchard/k8s-validate-$version
if [ ! -x "$venv/bin/kubernetes-validate" ]; then
  say "installing kubernetes-validate $version into $venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "kubernetes-validate==$version"
fi
kv=$venv/bin/kubernetes-validate

passed=0
for k in 1.33.0 1.37.0; do
  for f in "$k8s"/*.yaml; do
    "$kv" --strict --quiet -k "$k" "$f" || { say "FAIL: $f against Kubernetes $k"; exit 1; }
  done
done
passed=$((passed + 1))
say "schema: every manifest valid for Kubernetes 1.33 and 1.37 (strict)"

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's/completionMode: Indexed/completionMod: Indexed/' "$k8s/orchard-indexed-job.yaml" >"$tmp/bad.yaml"
if "$kv" --strict --quiet "$tmp/bad.yaml" >/dev/null 2>&1; then
  say "FAIL: a misspelt field passed the schema check"
  exit 1
fi
passed=$((passed + 1))
say "schema: a misspelt field is rejected"

"$venv/bin/python" - "$k8s" <<'PY'
import pathlib, sys, yaml

k8s = pathlib.Path(sys.argv[1])
docs = {}
for f in sorted(k8s.glob("*.yaml")):
    for d in yaml.safe_load_all(f.read_text()):
        docs[(d["kind"], d["metadata"]["name"])] = d

def fail(msg):
    print(f"test-k8s: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)

pvc = docs.get(("PersistentVolumeClaim", "orchard-data")) or fail("no PVC orchard-data")
if "ReadWriteMany" not in pvc["spec"]["accessModes"]:
    fail("the PVC must be ReadWriteMany: shard pods share it across nodes")
job = docs.get(("Job", "orchard-batch")) or fail("no Job orchard-batch")
merge = docs.get(("Job", "orchard-merge")) or fail("no Job orchard-merge")
spec = job["spec"]
if spec.get("completionMode") != "Indexed":
    fail("orchard-batch is not an Indexed Job")
(c,) = spec["template"]["spec"]["containers"]
env = {e["name"]: e.get("value") for e in c.get("env", [])}
if env.get("ORCHARD_SHARDS") != str(spec["completions"]):
    fail(f"ORCHARD_SHARDS {env.get('ORCHARD_SHARDS')} != completions {spec['completions']}")
cmd = " ".join(c.get("command", []) + c.get("args", []))
for needle in ["orchard batch", "--out /data/out", '--shard "${JOB_COMPLETION_INDEX}/${ORCHARD_SHARDS}"']:
    if needle not in cmd:
        fail(f"the shard command lacks {needle!r}: {cmd}")
(m,) = merge["spec"]["template"]["spec"]["containers"]
if m["command"] != ["orchard", "batch", "merge", "/data/out"]:
    fail(f"the merge command is {m['command']}")
for j in (job, merge):
    claims = [v["persistentVolumeClaim"]["claimName"] for v in j["spec"]["template"]["spec"]["volumes"]]
    if claims != ["orchard-data"]:
        fail(f"{j['metadata']['name']} mounts {claims}, not the PVC orchard-data")
    if j["spec"]["template"]["spec"]["restartPolicy"] != "Never":
        fail("podFailurePolicy needs restartPolicy Never")
print("test-k8s: structure: Indexed, shards == completions, JOB_COMPLETION_INDEX, one shared PVC", file=sys.stderr)
PY
passed=$((passed + 1))
say "$passed passed, 0 failed"
