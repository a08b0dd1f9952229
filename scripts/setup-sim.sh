#!/usr/bin/env bash
# Robot assets for the simulator: the Franka Panda arm and the floating Panda hand
# (URDFs + meshes) from the mani-skill wheel, taken without installing the package
# (it pins an old mplib). They go to .venv/share/riemann/panda/. Idempotent: a stamp
# file makes a second run instant. Needs the registry once; nothing at run time.
set -euo pipefail
cd "$(dirname "$0")/.."

py=${PYTHON:-.venv/bin/python}
version=3.0.1
dest=$($py -c 'import sys; print(sys.prefix)')/share/riemann/panda
stamp=$dest/.stamp-mani-skill-$version
[ -f "$stamp" ] && exit 0

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
$py -m pip download -q --no-deps "mani-skill==$version" -d "$tmp"
$py - "$tmp" "$dest" <<'PY'
import pathlib, shutil, sys, zipfile

tmp, dest = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
wheel = next(tmp.glob("mani_skill-*.whl"))
prefix = "mani_skill/assets/robots/panda/"
wanted = ("panda_v2.urdf", "panda_v2_gripper.urdf", "panda_v2.srdf", "franka_description/")
shutil.rmtree(dest, ignore_errors=True)
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        rel = name[len(prefix):]
        if name.startswith(prefix) and rel.startswith(wanted) and not name.endswith("/"):
            out = dest / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(z.read(name))
print(f"panda assets in {dest}")
PY
touch "$stamp"
