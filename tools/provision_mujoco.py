"""Fetch MuJoCo 3.17.0 and Gymnasium 1.4.0's Hopper-v5 and Walker2d-v5 model files.

Called by tools/provision-mujoco, cargo's rustc wrapper, the first time anything builds. Both come
from PyPI wheels (zip files), checked against their SHA-256 before anything is unpacked, and land
in target/mujoco (lib/ and models/), which .cargo/config.toml points the build at. Every file is
written beside its final name and renamed into place, so concurrent first builds cannot see a
half-written library.
"""

import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile

MUJOCO = ("mujoco==3.17.0", "d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874")
GYMNASIUM = ("gymnasium==1.4.0", "1cb947c59e7c72d8eabb2c2274c00cd20948e69f8452a9ef4092223be24fdf0e")
LIBRARY = "mujoco/libmujoco.so.3.17.0"
MODELS = ["hopper.xml", "walker2d_v5.xml"]
MODEL_DIR = "gymnasium/envs/mujoco/assets/"
LICENSE = "gymnasium-1.4.0.dist-info/licenses/LICENSE"


def fail(what, why, where):
    sys.stderr.write(
        f"""
phaserl: could not provision {what}: {why}
  The build needs MuJoCo 3.17.0 (libmujoco.so) and Gymnasium 1.4.0's hopper.xml and
  walker2d_v5.xml. It fetches them from PyPI with
    python3 -m pip download --no-deps --only-binary=:all: --python-version 3.11 \\
      --platform manylinux_2_28_x86_64 mujoco==3.17.0 gymnasium==1.4.0
  To do it by hand (offline machines), unzip those two wheels and put
    mujoco/libmujoco.so.3.17.0  into {where['lib']}/, with a link libmujoco.so -> libmujoco.so.3.17.0
    {MODEL_DIR}{{hopper.xml,walker2d_v5.xml}}  into {where['models']}/
  or set MUJOCO_DYNAMIC_LINK_DIR to a folder holding your own libmujoco.so (3.17.0 exactly)
  and PHASERL_MUJOCO_MODELS to a folder holding the two model files.
"""
    )
    sys.exit(1)


def fetch(spec, sha, tmp, where):
    """Download one wheel into tmp and check its hash; returns its path."""
    name = spec.split("==")[0]
    cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
           "--python-version", "3.11", "--platform", "manylinux_2_28_x86_64", "-d", tmp, spec]
    sys.stderr.write(f"phaserl: fetching {spec} from PyPI (first build only)\n")
    try:
        done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    except OSError as e:
        fail(spec, f"cannot run pip ({e})", where)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["pip failed"])[-1]
        fail(spec, f"pip download failed: {last}", where)
    wheels = [f for f in os.listdir(tmp) if f.startswith(name + "-") and f.endswith(".whl")]
    if len(wheels) != 1:
        fail(spec, "pip did not leave exactly one wheel", where)
    path = os.path.join(tmp, wheels[0])
    with open(path, "rb") as f:
        got = hashlib.sha256(f.read()).hexdigest()
    if got != sha:
        fail(spec, f"{wheels[0]} has SHA-256 {got}, expected {sha}", where)
    return path


def place(data, path):
    """Write data to path atomically."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".part-")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main():
    where = {
        "lib": os.environ.get("MUJOCO_DYNAMIC_LINK_DIR", ""),
        "models": os.environ.get("PHASERL_MUJOCO_MODELS", ""),
    }
    default_lib = os.environ.get("PHASERL_MUJOCO_DEFAULT_LIB", "")
    if not where["lib"] or not where["models"]:
        fail("MuJoCo", "MUJOCO_DYNAMIC_LINK_DIR or PHASERL_MUJOCO_MODELS is not set "
             "(run cargo from inside the phaserl checkout)", where)
    with tempfile.TemporaryDirectory() as tmp:
        if not os.path.isfile(os.path.join(where["lib"], "libmujoco.so")):
            if os.path.realpath(where["lib"]) != os.path.realpath(default_lib):
                fail("MuJoCo", f"MUJOCO_DYNAMIC_LINK_DIR={where['lib']} holds no libmujoco.so "
                     "(a folder you set is used as it is, never filled)", where)
            wheel = fetch(*MUJOCO, tmp, where)
            with zipfile.ZipFile(wheel) as z:
                place(z.read(LIBRARY), os.path.join(where["lib"], "libmujoco.so.3.17.0"))
            link = os.path.join(where["lib"], f".link-{os.getpid()}")
            os.symlink("libmujoco.so.3.17.0", link)
            os.replace(link, os.path.join(where["lib"], "libmujoco.so"))
        if not all(os.path.isfile(os.path.join(where["models"], m)) for m in MODELS):
            wheel = fetch(*GYMNASIUM, tmp, where)
            with zipfile.ZipFile(wheel) as z:
                place(z.read(LICENSE), os.path.join(where["models"], "LICENSE.gymnasium"))
                for m in MODELS:
                    place(z.read(MODEL_DIR + m), os.path.join(where["models"], m))


if __name__ == "__main__":
    main()
