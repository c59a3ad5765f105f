# Sets up the environment that `--features libtorch` builds and runs in (docs/devices.md, "The
# LibTorch backend"): tch links the libtorch of a pip-installed PyTorch, found through the `python3` first
# on PATH. Source it with that venv's directory:
#
#   python3 -m venv ~/venv-libtorch && ~/venv-libtorch/bin/pip install torch==2.9.0
#   source scripts/libtorch-env.sh ~/venv-libtorch
#   cargo build --release --features libtorch
#
# tch 0.22 wraps PyTorch 2.9.0's C++ API; newer ones do not build with it (2.15's headers need
# C++20 and drop functions tch wraps).
venv=${1:?usage: source scripts/libtorch-env.sh VENV_DIRECTORY}
torch_lib=$("$venv/bin/python" -c 'import os, torch; print(os.path.dirname(torch.__file__))')/lib \
  || return 1
export LIBTORCH_USE_PYTORCH=1
export PATH="$venv/bin:$PATH"
# The binary finds libtorch_cpu.so, libc10.so and the NVIDIA libraries they name here.
export LD_LIBRARY_PATH="$torch_lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
