#!/usr/bin/env bash
# Packs what the GPU image lacks (mujoco, mujoco-mjx, the test extra's models and peers, and their
# own needs) for Python 3.12, as .gpu/site.tar.xz, for experiments/gpu_run.sh. Run here, where pip
# reaches PyPI; the versions are this venv's. The wheels (73 MB) are more than a call may carry,
# the packed folder (about 46 MB) is not. Both folders should be in .git/info/exclude.
set -eu -o pipefail
PIP=${PIP:-.venv/bin/pip}
ver() { $PIP show "$1" | awk '/^Version/{print $2}'; }
PLAT="--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64"
PLAT="$PLAT --platform manylinux2014_x86_64 --platform manylinux1_x86_64 --platform any"
pkgs=""
for p in mujoco mujoco-mjx myo-sim gymnasium pycapacity farama-notifications glfw pyopengl websockets trimesh cvxopt; do
  pkgs="$pkgs $p==$(ver $p)"
done
mkdir -p .whl .gpu
$PIP download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp $PLAT -d .whl $pkgs
rm -rf /tmp/gpu_pack && mkdir -p /tmp/gpu_pack
$PIP install -q --no-deps --no-compile --only-binary=:all: --python-version 3.12 --implementation cp $PLAT \
  --target /tmp/gpu_pack/site312 .whl/*.whl
tar cJf .gpu/site.tar.xz -C /tmp/gpu_pack site312
du -h .gpu/site.tar.xz
