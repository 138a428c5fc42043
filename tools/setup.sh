#!/usr/bin/env bash
# Install everything the project needs, on a fresh Debian machine or a dev box.
#
#   tools/setup.sh          the host tools: a virtualenv in .venv with `host`
#   tools/setup.sh --dev    also the test tools: pytest, hypothesis, ruff, mypy,
#                           pre-commit, PlatformIO (offline-ready) and, when run
#                           as root, Debian's Python headers (for the card
#                           parser's C extension), doctest, ARM cross compiler and
#                           clang-format (for .pre-commit-config.yaml)
#
# Idempotent: a second run installs nothing new. Needs only PyPI and Debian.
set -euo pipefail
cd "$(dirname "$0")/.."

dev=0
[ "${1:-}" = "--dev" ] && dev=1

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
# setuptools >= 77 (pyproject.toml's build requirement) in the venv too, so that
# `python setup.py build_ext --inplace` rebuilds host.card._cparse there
.venv/bin/python -m pip install -q "setuptools>=77" >/dev/null 2>&1 || true

if [ $dev = 1 ]; then
  # python3-dev: the headers the card parser's C extension compiles against, for a
  # Debian python3 (installed before pip, which builds the extension)
  debs=(g++ python3-dev doctest-dev gcc-arm-none-eabi libnewlib-arm-none-eabi
        libstdc++-arm-none-eabi-dev libstdc++-arm-none-eabi-newlib clang-format)
  missing=()
  for p in "${debs[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ]; then
      echo "setup: apt-get install ${missing[*]}"
      apt-get update -qq
      DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
    else
      echo "setup: missing Debian packages (run as root to install): ${missing[*]}" >&2
    fi
  fi
fi

# setuptools' "Editable installation ... careful with folders ... same name as
# your package" box is advice for other layouts (here the package is the
# folder): silenced by its message, every other warning still shows.
quiet_editable="ignore:Editable installation"
if [ $dev = 1 ]; then
  echo "setup: pip install -e .[dev]"
  PYTHONWARNINGS="$quiet_editable" .venv/bin/python -m pip install -q -e '.[dev]'
else
  echo "setup: pip install -e ."
  PYTHONWARNINGS="$quiet_editable" .venv/bin/python -m pip install -q -e .
fi

if [ $dev = 1 ]; then
  # PlatformIO's SCons from PyPI, registered as its core package (no registry).
  . tools/pio/env.sh
  .venv/bin/python tools/pio/offline_setup.py
fi
echo "setup: done"
